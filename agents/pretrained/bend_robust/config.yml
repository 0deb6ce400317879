UltraSpine/Bend-v3:
  algo: ppo
  policy: MlpPolicy
  n_timesteps: 3000000
  n_envs: 32
  normalize: true
  vec_env: native
  device: cpu
  env_threads: 1
  env_kwargs:
    randomization:
      gear_ratio_error: 0.15
    reward:
      success: 5.0
    faults: lab
    observe_history: 10
    observe_gear_ratio_error: true
  policy_kwargs:
    net_arch:
    - 256
    - 256
    log_std_init: -1.5
  critic_only:
  - gear_ratio_error
  hyperparams:
    learning_rate: 0.0002
    n_steps: 128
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
  action_mode: filtered_offset
  max_offset: 0.05
  lr_schedule: linear
  lr_final: 0.1
  max_minutes: 45.0
  seed: 0
  distill: null
  torch_threads: 1
