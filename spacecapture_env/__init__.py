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
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"

DECISION_RATE_HZ = 20.0
ENTRY_POINT = "spacecapture_env.env:SpaceCaptureEnv"
ENV_IDS = {
    "SpaceCapture-Paper-v1": {"scenario": "paper", "time_limit_s": 120.0},
    "SpaceCapture-CaseA-v1": {"scenario": "A", "time_limit_s": 150.0},
    "SpaceCapture-CaseB-v1": {"scenario": "B", "time_limit_s": 150.0},
    "SpaceCapture-CaseC-v1": {"scenario": "C", "time_limit_s": 150.0},
    "SpaceCapture-Random-v1": {"scenario": "random", "time_limit_s": 150.0},
    "SpaceCapture-v1": {"time_limit_s": 120.0},
}


def _register_all() -> None:
    for env_id, kwargs in ENV_IDS.items():
        if env_id in registry:
            continue
        register(
            id=env_id,
            entry_point=ENTRY_POINT,
            kwargs=dict(kwargs),
            max_episode_steps=round(kwargs["time_limit_s"] * DECISION_RATE_HZ),
        )


_register_all()
