# RecurrentPPO hyper-parameters for spacecapture, in rl-baselines3-zoo's format (its name: ppo_lstm), run as
# they are by
#   python -m rl_zoo3.train --algo ppo_lstm --env ID --gym-packages spacecapture_env --conf-file agents/hyperparams/ppo_lstm.yml
# and by `spacecapture train --algo ppo_lstm`, which reads them without eval (agents/hyperparam_schema.py; unknown
# keys are errors).  RecurrentPPO (sb3-contrib) is PPO with an LSTM between the observation and the actor and
# critic heads; the evaluator carries its state through an episode and resets it at each episode start.
# spacecapture train builds MlpLstmPolicy as agents/lstm_policy.py's SegmentedLstmPolicy (same numbers, ≈ 6×
# faster training: results/learner/lstm-1M/bench_segmented.py); rl_zoo3 builds sb3-contrib's own class.
# Top-level keys are env ids or "default": as in rl_zoo3 an env's own section, if any, replaces "default" whole
# (no merging); `spacecapture train --set KEY=VALUE` applies last.  Strings that rl_zoo3 evaluates (policy_kwargs)
# may hold literals, dict(...) and nn.Tanh / nn.ReLU / nn.ELU only.  Behaviour cloning (--bc-demos) does not
# support RecurrentPPO.
#
# The env (spacecapture_env/env.py): 20 Hz decisions, Case A/B/C episodes of 3000 steps (150 s) that usually
# end by capture after 45–80 s (900–1600 steps); dense potential-based progress reward plus +10 on capture.
default:
  # The run length rl_zoo3 needs (-n overrides it); spacecapture train's default for --timesteps.
  n_timesteps: !!float 1e5
  n_envs: 4
  policy: MlpLstmPolicy
  # No frame_stack (1): the observation has no target velocity, and the LSTM's memory of past camera readings
  # is what replaces the 4 stacked frames of ppo.yml (whose velocity estimate is weak, see there).
  # Normalize observations (mixed units), not rewards (keeps the capture bonus's weight); see ppo.yml.
  normalize: {norm_obs: true, norm_reward: false}
  # The update settings are PPO's (ppo.yml), so the two compare on the memory alone.
  n_steps: 1024          # per env: 4 × 1024 = 4096 steps (≈ 1.4 episodes) per update
  batch_size: 256
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.998           # horizon 500 steps = 25 s, as for PPO (see ppo.yml)
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  # One LSTM layer of 256 units for the actor and one for the critic (sb3-contrib's defaults), then
  # pi/vf [256] heads; tanh and log_std_init −1 (σ ≈ 0.37 of full scale) as in ppo.yml.
  policy_kwargs: "dict(net_arch=dict(pi=[256], vf=[256]), activation_fn=nn.Tanh, log_std_init=-1.0,
    ortho_init=True, lstm_hidden_size=256, n_lstm_layers=1, enable_critic_lstm=True)"

# The defaults above were chosen for Case B (the path misses the GWS and crosses the current CWS).  An env section
# added here must be complete (n_timesteps included): rl_zoo3 does not merge it with "default".
