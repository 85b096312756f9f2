# TQC hyper-parameters for spacecapture, in rl-baselines3-zoo's format, run as they are by
#   python -m rl_zoo3.train --algo tqc --env ID --gym-packages spacecapture_env --conf-file agents/hyperparams/tqc.yml
# and by `spacecapture train --algo tqc`, which reads them without eval (agents/hyperparam_schema.py; unknown keys
# are errors).  TQC (Truncated Quantile Critics, sb3-contrib) is SAC with distributional critics: each critic
# predicts n_quantiles quantiles of the return, and the target drops the largest top_quantiles_to_drop_per_net
# of each critic's (its control of overestimation, where SAC takes the minimum of two critics).
# Top-level keys are env ids or "default": as in rl_zoo3 an env's own section, if any, replaces "default" whole
# (no merging); `spacecapture train --set KEY=VALUE` applies last.  Strings that rl_zoo3 evaluates (policy_kwargs)
# may hold literals, dict(...) and nn.Tanh / nn.ReLU / nn.ELU only.  Behaviour cloning (--bc-demos) does not
# support TQC.
#
# The env (spacecapture_env/env.py): 20 Hz decisions, Case A/B/C episodes of 3000 steps (150 s) that usually
# end by capture after 45–80 s (900–1600 steps); dense potential-based progress reward plus +10 on capture.
default:
  # The run length rl_zoo3 needs (-n overrides it); spacecapture train's default for --timesteps.
  n_timesteps: !!float 1e5
  n_envs: 1
  policy: MlpPolicy
  # No target velocity in the observation: 4 stacked frames (0.15 s) give the position trend but a noisy
  # velocity (≈ 45 mm/s from the 5 mm camera noise, vs 30–80 mm/s target speeds); see ppo.yml.  Compare 8–16.
  frame_stack: 4
  # No normalization, as in sac.yml and td3.yml: rl_zoo3 stacks frames *after* VecNormalize, and its off-policy
  # algorithms then store the unstacked original observation in a replay buffer sized for the stack (a
  # ValueError at the first step), so a file rl_zoo3 runs cannot have both.  spacecapture train stacks first and
  # can: add --set 'normalize={norm_obs: true, norm_reward: false}' to compare.
  normalize: false
  # The replay and update settings are SAC's (sac.yml).
  buffer_size: 300000    # ≈ 100 episodes, 4 h of simulated time
  batch_size: 256
  learning_starts: 5000  # ≈ 2 episodes of random actions before the first update
  learning_rate: 3.0e-4
  gamma: 0.995           # horizon 200 steps = 10 s, as for SAC (see sac.yml)
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  # Tuned toward entropy −3 (−dim action) from α = 0.1, as for SAC: the rewards are small (see sac.yml).
  ent_coef: auto_0.1
  # sb3-contrib's defaults: 2 critics × 25 quantiles, the top 2 of each dropped (the target keeps 46 of 50).
  top_quantiles_to_drop_per_net: 2
  policy_kwargs: "dict(net_arch=[256, 256], activation_fn=nn.ReLU, n_quantiles=25, n_critics=2)"

# The defaults above were chosen for Case B (the path misses the GWS and crosses the current CWS).  An env section
# added here must be complete (n_timesteps included): rl_zoo3 does not merge it with "default".
