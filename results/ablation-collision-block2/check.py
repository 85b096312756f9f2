"""collision_aware on vs off on the second training-side block (seeds 300 100–300 199), Cases A, B, C and Random.

    python results/ablation-collision-block2/check.py [WORKERS]

Writes outcomes.json here (per episode: seed → outcome) and prints each cell's counts and wall time.
"""

import json
import sys
from multiprocessing import Pool
from pathlib import Path

from baselines.ablation import env_id, run_cell

SEEDS = list(range(300_100, 300_200))
VARIANTS = (("cpc", "cpc", {}), ("cpc −collision_aware", "cpc", {"collision_aware": False}))

if __name__ == "__main__":
    jobs = [(env_id(case), v, SEEDS) for case in ("A", "B", "C", "Random") for v in VARIANTS]
    with Pool(int(sys.argv[1]) if len(sys.argv) > 1 else 1) as pool:
        cells = pool.map(run_cell, jobs, chunksize=1)
    out = [
        {
            "env_id": c["env_id"],
            "variant": c["variant"],
            "switches": c["switches"],
            "wall_time_s": c["wall_time_s"],
            "outcomes": {str(e["seed"]): e["termination_reason"] or "time limit" for e in c["per_episode"]},
        }
        for c in cells
    ]
    Path(__file__).with_name("outcomes.json").write_text(json.dumps(out, indent=1), encoding="utf-8")
    for c in out:
        counts = {k: list(c["outcomes"].values()).count(k) for k in sorted(set(c["outcomes"].values()))}
        print(c["env_id"], c["variant"], counts, c["wall_time_s"], flush=True)
