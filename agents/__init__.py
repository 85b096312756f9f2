"""Agents for spacecapture: the benchmark's evaluator, its figures and the ``spacecapture`` command line.

* :mod:`agents.evaluate` — one evaluator for scripted experts and saved SB3 models alike
  (fixed evaluation seeds, per-episode metrics, bootstrap confidence intervals);
* :mod:`agents.plots` — the figures of Xu et al. (2009), Figs. 6–8, for a recorded episode, and GIF/MP4 writing;
* :mod:`agents.cli` — the ``spacecapture`` console script (``spacecapture evaluate ...``).

Nothing is imported here, so ``import agents`` stays cheap and has no side effects.
"""
