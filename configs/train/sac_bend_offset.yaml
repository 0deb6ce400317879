# SAC on UltraSpine/Bend-v3 with the spindle-offset action (agents/controllers/action_modes.py): the policy
# corrects the nominal spindle angles of the target by up to +-0.3 rad and learns the compensation of the
# gear-ratio error (up to 15 % per drum, drawn anew each episode).
UltraSpine/Bend-v3:
  algo: sac
  policy: MlpPolicy
  n_timesteps: 150000
  n_envs: 1
  vec_env: native
  normalize: true
  action_mode: offset
  max_offset: 0.3           # [rad]
  env_kwargs:
    randomization:
      gear_ratio_error: 0.15
  policy_kwargs:
    net_arch: [64, 64]
  hyperparams:
    learning_rate: 0.0007
    buffer_size: 200000
    batch_size: 128
    gamma: 0.98
    tau: 0.02
    train_freq: 1
    gradient_steps: 1
    learning_starts: 5000
  eval_freq: 10000
  eval_episodes: 10
  checkpoint_freq: 10000
  final_eval_episodes: 100
