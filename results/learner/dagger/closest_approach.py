"""Diagnostic beside the evaluator: each model's closest decision-time approach on the 20 evaluation episodes.

    python results/learner/dagger/closest_approach.py RUN_DIR ... > results/learner/dagger/closest_approach.json

The episodes are the evaluator's (agents.rollout.run_episode, seeds agents.eval_seeds.evaluation_seeds(20, 0));
an observer keeps the smallest ``info["capture_error"]`` (m) seen after a decision (0.2 s apart at 5 Hz: the
sub-step capture test may see a slightly closer point).  Not a benchmark metric: it shows near misses.
"""

import json
import sys

import numpy as np

from agents.eval_seeds import evaluation_seeds
from agents.evaluate import load_policy, make_env
from agents.rollout import EpisodeObserver, run_episode

ENV_ID = "SpaceCapture-Paper-Learn-v1"
EPISODES = 20


class Closest(EpisodeObserver):
    def __init__(self) -> None:
        self.d = np.inf

    def on_reset(self, obs, info) -> None:
        self.d = float(info["capture_error"])

    def on_step(self, step, action, obs, reward, info, done) -> None:
        self.d = min(self.d, float(info["capture_error"]))


out = {}
for run_dir in sys.argv[1:]:
    env = make_env(ENV_ID)
    policy = load_policy(f"{run_dir}/checkpoints/step_0000000000.zip", env)
    closest, successes = [], 0
    for seed in evaluation_seeds(EPISODES, 0):
        watch = Closest()
        result = run_episode(env, policy, seed, observers=[watch])
        closest.append(watch.d)
        successes += result.success
    env.close()
    out[run_dir.rstrip("/").split("/")[-1]] = {
        "successes": successes,
        "episodes": EPISODES,
        "median_closest_m": float(np.median(closest)),
        "max_closest_m": float(np.max(closest)),
        "closest_m": closest,
    }
print(json.dumps(out, indent=2))
