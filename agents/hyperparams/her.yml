# SAC or TQC with hindsight experience replay (HER) on the goal-conditioned observation, in rl-baselines3-zoo's
# format, run as it is by
#   python -m rl_zoo3.train --algo tqc --env SpaceCapture-Paper-Learn-v1 --gym-packages spacecapture_env \
#       --conf-file agents/hyperparams/her.yml --env-kwargs obs_mode:"'goal'"
# and by
#   spacecapture train --algo tqc --env SpaceCapture-Paper-Learn-v1 --env-kwargs '{"obs_mode": "goal"}' \
#       --hyperparams agents/hyperparams/her.yml
# (--algo sac takes the same file: it sets no TQC-only key).  spacecapture train reads it without eval
# (agents/hyperparam_schema.py): replay_buffer_class may only be HerReplayBuffer, replay_buffer_kwargs only
# n_sampled_goal (1–64) and goal_selection_strategy (future, final, episode).
#
# obs_mode "goal" (spacecapture_env/observation.py): a Dict of observation (12 sensors + time fraction),
# achieved_goal (measured end-effector position, velocity) and desired_goal (filtered target position,
# velocity); the reward is compute_reward's sparse 0 at a capture-test gap, else −1, which HER recomputes for
# relabelled goals.  SpaceCapture-Paper-Learn-v1: 5 Hz decisions, 120 s (600 decisions) time limit.
default:
  n_timesteps: !!float 2e5
  n_envs: 1
  policy: MultiInputPolicy  # the Dict observation (SB3's CombinedExtractor: the keys' arrays concatenated)
  # One frame: HER relabels the goals of single transitions, and the stacked Dict would stack the goals too.
  frame_stack: 1
  # Off: the run's statistics files (agents/normalization.py) and the evaluator's adapter hold one array, not a
  # Dict; spacecapture train refuses normalize with HER.  (SB3's VecNormalize could, with norm_obs_keys.)
  normalize: false
  replay_buffer_class: HerReplayBuffer
  # 4 relabelled goals per real one, drawn from later in the same episode (the HER paper's "future", k = 4).
  replay_buffer_kwargs: "dict(n_sampled_goal=4, goal_selection_strategy='future')"
  # ≈ 1000 episodes of 600 decisions (episodes ending by capture are shorter): HER reuses old episodes with
  # new goals, so a buffer far larger than a few episodes pays; each transition is ~55 values (~0.2 kB).
  buffer_size: 600000
  batch_size: 256
  # HER samples whole episodes only: two full-length episodes (2 × 600 decisions) of random actions first.
  learning_starts: 1200
  learning_rate: 1.0e-3  # rl_zoo3's HER settings (FetchReach, parking) for short sparse-reward horizons
  # 5 Hz decisions: γ = 0.98 is a horizon of 1/(1−γ) = 50 decisions = 10 s, the last approach to the target;
  # with −1 per step the values stay within [−50, 0].  sac.yml's 0.995 is 200 decisions at 20 Hz (also 10 s).
  gamma: 0.98
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs: "dict(net_arch=[256, 256])"
