# TD3 from scratch on the env's own action (spindle speeds), gear ratios off by up to 15 % per drum
# (drawn anew each episode). 16 envs per step, 2 gradient steps per step of the 16.
UltraSpine/Bend-v3:
  algo: td3
  policy: MlpPolicy
  n_timesteps: 800000
  n_envs: 16
  vec_env: native
  env_threads: 1
  torch_threads: 1
  normalize: true           # VecNormalize on observations, saved with the model
  env_kwargs:
    randomization:
      gear_ratio_error: 0.15
  policy_kwargs:
    net_arch: [256, 256]
  action_noise_std: 0.2     # Gaussian exploration noise on the action
  hyperparams:
    learning_rate: 0.0003
    buffer_size: 300000
    batch_size: 256
    gamma: 0.98
    tau: 0.005
    train_freq: 1           # every step of the 16 envs
    gradient_steps: 2
    learning_starts: 10000
  max_minutes: 15          # time box
  eval_freq: 50000          # [env steps] between held-out evaluations (eval/curve.jsonl)
  eval_episodes: 64         # the same validation episodes every round
  checkpoint_freq: 250000   # [env steps]
  final_eval_episodes: 100  # paired with both baselines at the end
