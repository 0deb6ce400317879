UltraSpine/BendTwist-v3:
  algo: ppo
  policy: MlpPolicy
  n_timesteps: 1500000
  n_envs: 32
  normalize: true
  vec_env: native
  env_threads: 0
  env_kwargs:
    randomization:
      gear_ratio_error: 0.15
  policy_kwargs:
    net_arch:
    - 256
    - 256
    log_std_init: -1.0
  critic_only: []
  hyperparams:
    learning_rate: 0.0003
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
  final_eval_episodes: 100
  action_mode: speed
  max_offset: 0.3
  lr_schedule: linear
  lr_final: 0.1
  max_minutes: 10.0
  seed: 1
  torch_threads: 0
