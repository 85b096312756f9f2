"""Each algorithm's hyper-parameters: one job, which keys an algorithm takes, their ranges, and what they must meet.

:func:`hyperparameter_schema` assembles, for each algorithm ``spacecapture
train`` offers (:data:`ALGOS`, from :mod:`agents.algorithms`), the keys
rl_zoo3 hands to its constructor (each with a checker of
:mod:`agents.hyperparam_checks`), its ``policy_kwargs`` and the run keys
(``n_envs``, ``policy``, ``frame_stack``, ``normalize``, ...).
:func:`validate_hyperparams` checks a whole section, including what only a
combination can break (a PPO minibatch larger than its rollout, a TQC that
drops all its quantiles, a recurrent critic asked to both share the actor's
LSTM and have its own).  File loading, ``--set`` overrides and the SB3
objects are :mod:`agents.hyperparam_schema`'s.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from .algorithms import ALGORITHMS, TRAINABLE, algorithm
from .hyperparam_checks import (
    HER_BUFFER_CLASSES,
    Checker,
    boolean,
    choice,
    entropy_coefficient,
    float_in,
    int_in,
    learning_rate,
    mapping,
    net_arch,
    normalize,
    optional,
    reject_unknown,
    replay_buffer_kwargs,
    schedule,
    target_entropy,
    timesteps,
    train_freq,
    zoo_expression,
)
from .safe_load import MAX_BUFFER_SIZE, MAX_CRITICS, MAX_LAYER_WIDTH, MAX_LAYERS, MAX_QUANTILES, MAX_ROLLOUT_STEPS

ALGOS = TRAINABLE  # spacecapture train's --algo choices
OFF_POLICY = tuple(name for name in ALGOS if ALGORITHMS[name].off_policy)
ON_POLICY = tuple(name for name in ALGOS if not ALGORITHMS[name].off_policy)
# activation_fn names → torch.nn class names: the file names one, model_kwargs maps it, nothing is evaluated.
TORCH_ACTIVATIONS = {"tanh": "Tanh", "relu": "ReLU", "elu": "ELU"}
ACTIVATIONS = tuple(TORCH_ACTIVATIONS)
NOISE_TYPES = ("normal",)  # rl_zoo3's "normal" is SB3's NormalActionNoise, the one this project builds
# Upper bounds, so that a typo (learning_rate=3e4, n_steps=1e9) is an error naming the key, not a NaN or a
# MemoryError deep inside torch.  Widths, layers, rollout and buffer sizes are shared with agents.safe_load.
MAX_BATCH_SIZE = 1 << 20
MAX_EPOCHS = 10_000  # PPO n_epochs and behaviour-cloning epochs
MAX_ENVS = 256
MAX_FRAME_STACK = 64
MIN_ROLLOUT_STEPS = 2  # n_steps × n_envs: advantages and minibatches need two samples
LOG_STD_RANGE = (-20.0, 2.0)  # SB3 clamps SAC's log σ to this range; beyond it PPO's σ is 0 or e² × full scale
# SB3 / sb3-contrib constructor defaults that the checks below and first_update_step need when a file leaves
# them out (tests/test_zoo.py compares them with the installed classes' signatures).
SB3_DEFAULTS: dict[str, dict[str, Any]] = {
    "ppo": {"n_steps": 2048, "batch_size": 64},
    "ppo_lstm": {"n_steps": 128, "batch_size": 128},
    "sac": {"learning_starts": 100},
    "td3": {"learning_starts": 100},
    "tqc": {"learning_starts": 100, "top_quantiles_to_drop_per_net": 2},
}
SB3_POLICY_DEFAULTS: dict[str, dict[str, Any]] = {
    "tqc": {"n_quantiles": 25},
    "ppo_lstm": {"enable_critic_lstm": True, "shared_lstm": False},
}

COMMON_SCHEMA: dict[str, Checker] = {
    "n_envs": int_in(1, MAX_ENVS),
    "frame_stack": int_in(1, MAX_FRAME_STACK),
    "normalize": normalize,
    "learning_rate": learning_rate,
    "batch_size": int_in(2, MAX_BATCH_SIZE),
    "gamma": float_in(0.0, 1.0, lo_open=True),
    "n_timesteps": timesteps,  # rl_zoo3's run length; spacecapture train's default for --timesteps
}
ON_POLICY_SCHEMA: dict[str, Checker] = {  # PPO and RecurrentPPO take the same constructor keys
    "n_steps": int_in(1, MAX_ROLLOUT_STEPS),
    "gae_lambda": float_in(0.0, 1.0),
    "ent_coef": float_in(0.0),
    "clip_range": schedule,
    "clip_range_vf": optional(schedule),
    "n_epochs": int_in(1, MAX_EPOCHS),
    "vf_coef": float_in(0.0),
    "max_grad_norm": float_in(0.0, lo_open=True),
    "target_kl": optional(float_in(0.0, lo_open=True)),
    "normalize_advantage": boolean,
    "use_sde": boolean,
    "sde_sample_freq": int_in(1, also=(-1,)),
}
REPLAY_SCHEMA: dict[str, Checker] = {  # every off-policy algorithm
    "buffer_size": int_in(1, MAX_BUFFER_SIZE),
    "learning_starts": int_in(0),
    "train_freq": train_freq,
    "gradient_steps": int_in(1, also=(-1,)),
    "tau": float_in(0.0, 1.0, lo_open=True),
}
MAX_ENTROPY_SCHEMA: dict[str, Checker] = {  # SAC and TQC: a squashed Gaussian actor with a tuned temperature
    "ent_coef": entropy_coefficient,
    "target_update_interval": int_in(1),
    "target_entropy": target_entropy,
    "use_sde": boolean,
    "sde_sample_freq": int_in(1, also=(-1,)),
    # Hindsight experience replay for the goal observation (obs_mode="goal"; agents/hyperparams/her.yml).
    "replay_buffer_class": choice(*HER_BUFFER_CLASSES),
    "replay_buffer_kwargs": replay_buffer_kwargs,
}
ALGO_SCHEMAS: dict[str, dict[str, Checker]] = {
    "ppo": ON_POLICY_SCHEMA,
    "ppo_lstm": ON_POLICY_SCHEMA,
    "sac": {**REPLAY_SCHEMA, **MAX_ENTROPY_SCHEMA},
    "tqc": {
        **REPLAY_SCHEMA,
        **MAX_ENTROPY_SCHEMA,
        # Of each critic's n_quantiles, the largest dropped from the target (the overestimation control).
        "top_quantiles_to_drop_per_net": int_in(0, MAX_QUANTILES - 1),
    },
    "td3": {
        **REPLAY_SCHEMA,
        "policy_delay": int_in(1),
        "target_policy_noise": float_in(0.0),
        "target_noise_clip": float_in(0.0),
        "noise_type": choice(*NOISE_TYPES),  # rl_zoo3 makes the noise only when this names it
        "noise_std": float_in(0.0),  # σ of the Gaussian exploration noise (NormalActionNoise), action units
    },
}
# Keys that configure the run, not the SB3 constructor.
RUN_KEYS = ("n_envs", "policy", "frame_stack", "normalize", "noise_type", "noise_std", "n_timesteps")


def check_algo(algo: Any) -> None:
    """``ValueError`` unless ``algo`` is one of :data:`ALGOS`."""
    algorithm(algo, ALGOS)


def run_defaults(algo: str) -> dict[str, Any]:
    """The run keys a section may leave out: one env, the algorithm's MLP policy, no stack, no normalization."""
    check_algo(algo)
    return {"n_envs": 1, "policy": ALGORITHMS[algo].default_policy, "frame_stack": 1, "normalize": False}


def _policy_kwargs_schema(algo: str) -> dict[str, Checker]:
    on_policy = algo in ON_POLICY
    schema: dict[str, Checker] = {
        "net_arch": net_arch(("pi", "vf") if on_policy else ("pi", "qf")),
        "activation_fn": choice(*ACTIVATIONS),
    }
    if algo != "td3":  # TD3's actor is deterministic: no σ
        schema["log_std_init"] = float_in(*LOG_STD_RANGE)
    if on_policy:
        schema["ortho_init"] = boolean
    else:
        schema["n_critics"] = int_in(1, MAX_CRITICS)
        schema["share_features_extractor"] = boolean
    if algo == "tqc":
        schema["n_quantiles"] = int_in(1, MAX_QUANTILES)
    if algo == "ppo_lstm":
        schema["lstm_hidden_size"] = int_in(1, MAX_LAYER_WIDTH)
        schema["n_lstm_layers"] = int_in(1, MAX_LAYERS)
        schema["enable_critic_lstm"] = boolean  # the critic has an LSTM of its own
        schema["shared_lstm"] = boolean  # the critic reads the actor's LSTM (needs enable_critic_lstm false)
    return schema


def _policy_kwargs(algo: str) -> Checker:
    check = mapping(_policy_kwargs_schema(algo))
    return lambda where, key, value: check(where, key, zoo_expression(where, key, value))


def hyperparameter_schema(algo: str) -> dict[str, Checker]:
    """Allowed top-level hyper-parameters of ``algo`` and their validators."""
    check_algo(algo)
    schema = dict(COMMON_SCHEMA)
    schema["policy"] = choice(*ALGORITHMS[algo].policies)
    schema.update(ALGO_SCHEMAS[algo])
    schema["policy_kwargs"] = _policy_kwargs(algo)
    return schema


def _default(params: Mapping[str, Any], algo: str, key: str) -> Any:
    return params.get(key, SB3_DEFAULTS[algo][key])


def _policy_default(params: Mapping[str, Any], algo: str, key: str) -> Any:
    return (params.get("policy_kwargs") or {}).get(key, SB3_POLICY_DEFAULTS[algo][key])


def _check_her(out: Mapping[str, Any], where: str) -> None:
    """HER's settings go together: the Dict policy, one frame, no VecNormalize."""
    if "replay_buffer_kwargs" in out and "replay_buffer_class" not in out:
        raise ValueError(f"{where}: 'replay_buffer_kwargs' needs 'replay_buffer_class: HerReplayBuffer'")
    if "replay_buffer_class" not in out:
        return
    if out.get("policy") != "MultiInputPolicy":
        raise ValueError(
            f"{where}: 'replay_buffer_class' HerReplayBuffer needs 'policy: MultiInputPolicy' (it reads the goal "
            f"observation's Dict), got {out.get('policy', 'the default MlpPolicy')!r}"
        )
    if out.get("frame_stack", 1) != 1:
        raise ValueError(f"{where}: 'frame_stack' must be 1 with HerReplayBuffer (goals are relabelled per frame)")
    if out.get("normalize", False) is not False:
        raise ValueError(
            f"{where}: 'normalize' must be false with HerReplayBuffer (the run's statistics files and the "
            "evaluator's adapter hold one observation array, not a Dict)"
        )


def _check_combinations(out: Mapping[str, Any], algo: str, where: str) -> None:
    _check_her(out, where)
    if algo in ON_POLICY:
        n_steps, n_envs, batch = _default(out, algo, "n_steps"), out.get("n_envs", 1), _default(out, algo, "batch_size")
        if not MIN_ROLLOUT_STEPS <= n_steps * n_envs <= MAX_ROLLOUT_STEPS:
            raise ValueError(
                f"{where}: 'n_steps' × 'n_envs' must be in [{MIN_ROLLOUT_STEPS}, {MAX_ROLLOUT_STEPS}], "
                f"got {n_steps} × {n_envs}"
            )
        if batch > n_steps * n_envs:
            raise ValueError(
                f"{where}: 'batch_size' {batch} exceeds one rollout, 'n_steps' × 'n_envs' = {n_steps * n_envs}"
            )
    if algo == "tqc":
        # The target keeps n_critics × (n_quantiles − dropped) quantiles: at least one per critic.
        n_quantiles = _policy_default(out, algo, "n_quantiles")
        dropped = _default(out, algo, "top_quantiles_to_drop_per_net")
        if dropped >= n_quantiles:
            raise ValueError(
                f"{where}: 'top_quantiles_to_drop_per_net' must be in [0, {n_quantiles - 1}] (below "
                f"policy_kwargs.n_quantiles = {n_quantiles}: the target needs a quantile per critic), got {dropped}"
            )
    if algo == "ppo_lstm" and _policy_default(out, algo, "shared_lstm"):
        if _policy_default(out, algo, "enable_critic_lstm"):
            raise ValueError(
                f"{where}: 'policy_kwargs.shared_lstm' true needs 'policy_kwargs.enable_critic_lstm' false (the "
                "critic either reads the actor's LSTM or has its own; enable_critic_lstm defaults to true)"
            )


def validate_hyperparams(params: Mapping[str, Any], algo: str, where: str = "hyper-parameters") -> dict[str, Any]:
    """``params`` checked against ``algo``'s schema, with numbers normalized; raises ``ValueError`` naming the key.

    Also checks what only a combination can break: an on-policy
    ``batch_size`` must not exceed ``n_steps × n_envs`` (one rollout), which
    must hold at least 2 steps; HerReplayBuffer needs ``MultiInputPolicy``,
    ``frame_stack`` 1 and ``normalize`` false; TQC's ``top_quantiles_to_drop_per_net`` must
    stay below ``policy_kwargs.n_quantiles``; RecurrentPPO's ``shared_lstm``
    excludes ``enable_critic_lstm``.
    """
    schema = hyperparameter_schema(algo)
    if not isinstance(params, Mapping):
        raise ValueError(f"{where} must be a mapping of hyper-parameters, got {type(params).__name__}")
    reject_unknown(params, schema, where)
    out = {key: schema[key](where, key, value) for key, value in params.items()}
    _check_combinations(out, algo, where)
    return out


def first_update_step(algo: str, params: Mapping[str, Any]) -> int:
    """Env steps after which the policy has first been updated: one on-policy rollout, or ``learning_starts``."""
    check_algo(algo)
    if algo in ON_POLICY:
        return int(_default(params, algo, "n_steps")) * int(params.get("n_envs", 1))
    return int(_default(params, algo, "learning_starts"))


__all__ = [
    "ACTIVATIONS",
    "ALGOS",
    "ALGO_SCHEMAS",
    "OFF_POLICY",
    "ON_POLICY",
    "RUN_KEYS",
    "SB3_DEFAULTS",
    "SB3_POLICY_DEFAULTS",
    "TORCH_ACTIVATIONS",
    "check_algo",
    "first_update_step",
    "hyperparameter_schema",
    "run_defaults",
    "validate_hyperparams",
]
