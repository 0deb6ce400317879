# PPO on UltraSpine/Bend-v3 with the spindle-offset action (agents/controllers/action_modes.py): the policy
# corrects the nominal spindle angles of the target by up to +-0.3 rad, so it starts as ik_open_loop and
# learns the compensation of the gear-ratio error (up to 15 % per drum, drawn anew each episode).
UltraSpine/Bend-v3:
  algo: ppo
  policy: MlpPolicy
  n_timesteps: 400000
  n_envs: 2
  vec_env: native
  normalize: true
  action_mode: offset
  max_offset: 0.3           # [rad]
  env_kwargs:
    randomization:
      gear_ratio_error: 0.15
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -1.5      # exploration std 0.22: offsets of ~0.07 rad, near the open-loop command
  hyperparams:
    learning_rate: 0.0001
    n_steps: 1024
    batch_size: 512
    n_epochs: 5
    gamma: 0.98
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    target_kl: 0.03        # stop an update early when the policy moves too far
  eval_freq: 20000
  eval_episodes: 10
  checkpoint_freq: 20000
  final_eval_episodes: 100
