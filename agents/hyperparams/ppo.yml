# PPO hyper-parameters for spacecapture, in rl-baselines3-zoo's format, run as they are by
#   python -m rl_zoo3.train --algo ppo --env ID --gym-packages spacecapture_env --conf-file agents/hyperparams/ppo.yml
# and by `spacecapture train`, which reads them without eval (agents/hyperparam_schema.py; unknown keys are errors).
# Top-level keys are env ids or "default": as in rl_zoo3 an env's own section, if any, replaces "default" whole
# (no merging); `spacecapture train --set KEY=VALUE` applies last.  Strings that rl_zoo3 evaluates (policy_kwargs)
# may hold literals, dict(...) and nn.Tanh / nn.ReLU / nn.ELU only.  Behaviour cloning settings are flags of
# `spacecapture train` (--bc-epochs, --bc-batch-size, --bc-lr), not keys here: rl_zoo3 would pass them to SB3.
#
# The env (spacecapture_env/env.py): 20 Hz decisions, Case A/B/C episodes of 3000 steps (150 s) that usually
# end by capture after 45–80 s (900–1600 steps); dense potential-based progress reward plus +10 on capture.
default:
  # The run length rl_zoo3 needs (-n overrides it); spacecapture train's default for --timesteps.
  n_timesteps: !!float 1e5
  n_envs: 4
  policy: MlpPolicy
  # The observation has no target velocity: the policy must difference successive camera readings.  4 frames
  # (0.15 s of history) is the cheap, customary choice and gives the target's *position* trend; it is a weak
  # velocity estimate: with the camera's σ = 5 mm a least-squares slope over k frames at 20 Hz has
  # σ_v = (σ/Δt)·sqrt(12/(k(k²−1))) ≈ 45 mm/s for k = 4 (15 mm/s for 8, 5 mm/s for 16), against target speeds
  # of 30–80 mm/s and a 20 mm/s capture tolerance.  Longer stacks (8–16) are the first thing to compare.
  frame_stack: 4
  # Observations mix unit circles, rad/s near 0.01 and metres near 1: normalize them.  Not the reward: the
  # capture bonus must keep its size next to the dense terms, and VecNormalize would rescale it per run.
  normalize: {norm_obs: true, norm_reward: false}
  n_steps: 1024          # per env: 4 × 1024 = 4096 steps (≈ 1.4 episodes) per update
  batch_size: 256
  n_epochs: 10
  learning_rate: 3.0e-4  # written 3.0e-4, not 3e-4: YAML 1.1 reads the latter as a string (refused)
  # Horizon 1/(1−γ) = 500 steps = 25 s: the time scale of an arm move at the 0.1 rad/s joint speed limit.
  # The capture bonus 1000+ steps away is carried by the potential-based progress term, not by γ.
  gamma: 0.998
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0          # exploration comes from the Gaussian's σ (log_std_init below), not an entropy bonus
  vf_coef: 0.5
  max_grad_norm: 0.5
  # net_arch pi/vf [256, 256]; tanh; log_std_init −1: σ ≈ 0.37 of full scale (full-scale random torques would
  # spin the base and hit joint limits).
  policy_kwargs: "dict(net_arch=dict(pi=[256, 256], vf=[256, 256]), activation_fn=nn.Tanh,
    log_std_init=-1.0, ortho_init=True)"

# The defaults above were chosen for Case B (the path misses the GWS and crosses the current CWS).  An env section
# added here must be complete (n_timesteps included): rl_zoo3 does not merge it with "default".
