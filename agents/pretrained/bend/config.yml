UltraSpine/Bend-v3:
  algo: ppo
  policy: MlpPolicy
  n_timesteps: 3800000
  n_envs: 32
  normalize: true
  vec_env: native
  device: cpu
  env_threads: 0
  env_kwargs:
    randomization:
      gear_ratio_error: 0.15
    reward:
      precision_worst: 3.0
    observe_history: 10
    observe_gear_ratio_error: true
  policy_kwargs:
    net_arch:
    - 256
    - 256
    log_std_init: -1.0
  critic_only:
  - gear_ratio_error
  hyperparams:
    learning_rate: 0.0001
    n_steps: 128
    batch_size: 1024
    n_epochs: 10
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    target_kl: 0.05
  action_noise_std: 0.0
  eval_freq: 100000
  eval_episodes: 64
  checkpoint_freq: 500000
  final_eval_episodes: 200
  action_mode: speed
  max_offset: 0.3
  lr_schedule: linear
  lr_final: 0.05
  max_minutes: 20.0
  seed: 1
  distill:
    teacher: oracle_feedback
    n_timesteps: 1500000
    expert_share: 1.0
    expert_share_steps: 300000
    gradient_steps: 200
    batch_size: 1024
    learning_rate: 0.0005
    buffer_size: 400000
    log_std: -2.0
  torch_threads: 0
