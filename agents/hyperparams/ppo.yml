# PPO hyper-parameters for spacecapture (rl-baselines3-zoo format: top-level keys are env ids or "default";
# "default" is read first, the env's own section over it, then `spacecapture train --set KEY=VALUE`).
# Allowed keys and their checks: agents/train.py (validate_hyperparams).  Unknown keys are errors.
#
# The env (spacecapture_env/env.py): 20 Hz decisions, Case A/B/C episodes of 3000 steps (150 s) that usually
# end by capture after 45–80 s (900–1600 steps); dense potential-based progress reward plus +10 on capture.
default:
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
  learning_rate: 3.0e-4  # written 3.0e-4, not 3e-4: YAML 1.1 reads the latter as a string (accepted too)
  # Horizon 1/(1−γ) = 500 steps = 25 s: the time scale of an arm move at the 0.1 rad/s joint speed limit.
  # The capture bonus 1000+ steps away is carried by the potential-based progress term, not by γ.
  gamma: 0.998
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0          # exploration comes from the Gaussian's σ (log_std_init below), not an entropy bonus
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: {pi: [256, 256], vf: [256, 256]}
    activation_fn: tanh
    log_std_init: -1.0   # σ ≈ 0.37 of full scale: full-scale random torques would spin the base and hit joint limits
    ortho_init: true
  # Behaviour cloning (--bc-demos): epochs over the demonstrations, minibatch size, Adam learning rate.
  bc_epochs: 20
  bc_batch_size: 256
  bc_lr: 1.0e-3

# The defaults above were chosen for Case B (the path misses the GWS and crosses the current CWS).
SpaceCapture-CaseB-v1: {}
