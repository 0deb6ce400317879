UltraSpine/Bend-v3:
  algo: ppo
  policy: MlpPolicy
  n_timesteps: 1500000
  n_envs: 16
  normalize: true
  vec_env: native
  device: cpu
  env_threads: 1
  env_kwargs:
    randomization:
      gear_ratio_error: 0.15
    reward:
      success: 5.0
    spine: rated
  policy_kwargs:
    net_arch:
    - 256
    - 256
    log_std_init: -2.0
  critic_only: []
  hyperparams:
    learning_rate: 0.0002
    n_steps: 256
    batch_size: 1024
    n_epochs: 10
    gamma: 0.98
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    target_kl: 0.03
  action_noise_std: 0.0
  eval_freq: 100000
  eval_episodes: 64
  checkpoint_freq: 250000
  final_eval_episodes: 200
  action_mode: feedback_offset
  max_offset: 0.1
  lr_schedule: linear
  lr_final: 0.1
  max_minutes: 45.0
  seed: 0
  distill: null
  torch_threads: 1
