"""The SAC + HER table of report.md from the evaluation files beside this script.

    python results/learner/her/summarize.py [--budget 200k]

Reads ``sac-her-Paper-sS.json`` (``spacecapture evaluate`` on 100 evaluation episodes) and
``sac-her-Paper-sS.eval_log.csv`` (the run's 5-episode evaluations every 10 k steps) for every seed
present (with ``--budget B``: ``sac-her-Paper-sS-B.json`` and ``sac-her-Paper-sS-B.eval_log.csv``),
and the expert's ``../cpc-Paper-Learn.json`` on the same episodes; prints the markdown
table with rliable's IQM over seeds and its stratified-bootstrap interval.
"""

from __future__ import annotations

import argparse
import csv
import json
import re
import statistics
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[2]))  # the repository root, for agents.robust_stats

from agents.robust_stats import stratified_bootstrap_iqm  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--budget", default="", help="the files' budget suffix, e.g. 200k (default: none)")
    budget = parser.parse_args().budget
    suffix = f"-{budget}" if budget else ""
    rows, scores = [], []
    pattern = re.compile(rf"sac-her-Paper-s(\d+){re.escape(suffix)}\.json")
    for path in sorted(p for p in HERE.glob("sac-her-Paper-s*.json") if pattern.fullmatch(p.name)):
        seed = pattern.fullmatch(path.name).group(1)
        run = json.loads(path.read_text())
        agg = run["aggregate"]
        errors = [e["final_capture_error"] for e in run["per_episode"]]
        log = list(csv.DictReader((HERE / f"{path.stem}.eval_log.csv").open()))  # the run's log up to that budget
        closest = min(float(r["mean_final_capture_error_m"]) for r in log)
        success = 100.0 * agg["success_rate"]["mean"]
        reasons = agg["termination_reasons"]
        scores.append(agg["success_rate"]["mean"])
        rows.append(
            f"| {seed} | {success:.0f} [{100 * agg['success_rate']['ci_low']:.0f}, "
            f"{100 * agg['success_rate']['ci_high']:.0f}] | {reasons.get('captured', 0)} / "
            f"{reasons.get('collision', 0)} / {reasons.get('time limit', 0)} | {statistics.median(errors):.3f} | "
            f"{max(float(r['mean_return']) for r in log):.0f} | {closest:.3f} |"
        )
    print("| training seed | success % [95 % CI] | captured / collision / time limit | median final error (m) "
          "| best 5-episode return during training | closest 5-episode mean final error (m) |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    print("\n".join(rows))
    stats = stratified_bootstrap_iqm({"Paper-Learn": scores})
    print(f"\nIQM over {stats['runs']} seeds: {100 * stats['iqm']:.0f} % "
          f"[{100 * stats['ci_low']:.0f}, {100 * stats['ci_high']:.0f}]")  # fmt: skip
    expert = json.loads((HERE.parent / "cpc-Paper-Learn.json").read_text())["aggregate"]
    print(f"cpc on the same episodes: {100 * expert['success_rate']['mean']:.0f} %")


if __name__ == "__main__":
    main()
