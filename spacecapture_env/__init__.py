"""spacecapture: a Gymnasium benchmark of a free-floating space robot capturing a moving target.

Importing the package registers the environment ids (string entry points, so
nothing heavy is imported until ``gym.make``):

=========================  ===================================================  ==========
id                         scenario                                             time limit
=========================  ===================================================  ==========
SpaceCapture-Paper-v1      Xu et al. (2009) §4 exactly; only the noise random   120 s
SpaceCapture-CaseA-v1      random, path crosses the GWS                         150 s
SpaceCapture-CaseB-v1      random, misses the GWS, crosses the current CWS      150 s
SpaceCapture-CaseC-v1      random, misses the current CWS, crosses the RWS      150 s
SpaceCapture-Random-v1     mix of A, B, C, curved paths and some Case D         150 s
SpaceCapture-v1            fully configured by keyword arguments                120 s
=========================  ===================================================  ==========

The learner's ids, ``SpaceCapture-{Paper,CaseA,CaseB,CaseC,Random}-Learn-v1``
(:data:`LEARNER_ENV_IDS`), pose the same scenarios, physics and capture test
(10 mm, 0.02 m/s) through the interface a learner needs (:data:`LEARNER_KWARGS`):
rate commands at 5 Hz, the capture and collision tests at every physics
sub-step, and the target estimate of the expert's own filter in the
observation (``obs_mode="estimate"``; pass ``obs_mode="goal"`` for a
goal-conditioned ``Dict``).  See the env docstring's Learner interface.

Every id also has a native vector env (:mod:`spacecapture_env.vector`):
``gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")`` steps N
envs in one call, their robots in one physics space, each env's trajectory the
single env's for its seed.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"

DECISION_RATE_HZ = 20.0
ENTRY_POINT = "spacecapture_env.env:SpaceCaptureEnv"
# gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point"): N envs stepped together, same kwargs.
VECTOR_ENTRY_POINT = "spacecapture_env.vector:make_vector_env"
ENV_IDS = {
    "SpaceCapture-Paper-v1": {"scenario": "paper", "time_limit_s": 120.0},
    "SpaceCapture-CaseA-v1": {"scenario": "A", "time_limit_s": 150.0},
    "SpaceCapture-CaseB-v1": {"scenario": "B", "time_limit_s": 150.0},
    "SpaceCapture-CaseC-v1": {"scenario": "C", "time_limit_s": 150.0},
    "SpaceCapture-Random-v1": {"scenario": "random", "time_limit_s": 150.0},
    "SpaceCapture-v1": {"time_limit_s": 120.0},
}


# The learner's interface: what changes is how a policy acts and sees, never the task.
LEARNER_DECISION_RATE_HZ = 5.0
LEARNER_KWARGS = {
    "control_mode": "rate",
    "decision_rate_hz": LEARNER_DECISION_RATE_HZ,
    "capture_check": "substep",
    "obs_mode": "estimate",
}
LEARNER_ENV_IDS = {
    env_id.replace("-v1", "-Learn-v1"): {**kwargs, **LEARNER_KWARGS}
    for env_id, kwargs in ENV_IDS.items()
    if "scenario" in kwargs
}


def _register_all() -> None:
    for env_id, kwargs in {**ENV_IDS, **LEARNER_ENV_IDS}.items():
        if env_id in registry:
            continue
        # No max_episode_steps: the env truncates itself at its own time_limit_s, the one owner of the
        # episode length (a registered TimeLimit cut gym.make(id, time_limit_s=200) at 120 s).
        register(id=env_id, entry_point=ENTRY_POINT, vector_entry_point=VECTOR_ENTRY_POINT, kwargs=dict(kwargs))


_register_all()
