"""Agents for spacecapture: the benchmark's evaluator, its figures and the ``spacecapture`` command line.

* :mod:`agents.evaluate` — one evaluator for scripted experts and saved SB3 models alike
  (fixed evaluation seeds, per-episode metrics, bootstrap confidence intervals);
* :mod:`agents.plots` — the figures of Xu et al. (2009), Figs. 6–8, for a recorded episode, and GIF/MP4 writing;
* :mod:`agents.cli` — the ``spacecapture`` console script (``spacecapture evaluate ...``);
* :mod:`agents.run_checks` — what is checked before a run starts (env-id mismatch, output paths, video format);
* :mod:`agents.algorithms` — the algorithms (SB3's and sb3-contrib's TQC, RecurrentPPO): one table of names,
  classes and kinds;
* :mod:`agents.hyperparam_schema`, :mod:`agents.zoo_literal` — rl-baselines3-zoo hyper-parameter files, read
  and validated without ``eval`` (per-algorithm keys in :mod:`agents.algorithm_hyperparams`, value checkers
  in :mod:`agents.hyperparam_checks`);
* :mod:`agents.robust_stats` — IQM, stratified bootstrap and performance profiles over runs (rliable).

Nothing is imported here, so ``import agents`` stays cheap and has no side effects.
"""
