# PPO on UltraSpine/Track-v3 with the spindle-offset action (agents/controllers/action_modes.py): the policy
# corrects the reference's nominal spindle angles by up to +-0.15 rad (a zero action is feed-forward IK
# along the reference) and sees the reference 0.1, 0.2 and 0.4 s ahead; gear ratios off by up to 15 % per
# drum, drawn anew each episode. The env and PPO's update on all CPUs.
UltraSpine/Track-v3:
  algo: ppo
  policy: MlpPolicy
  n_timesteps: 2000000
  n_envs: 32
  vec_env: native
  env_threads: 0            # all CPUs (a sweep trial: its own CPUs)
  torch_threads: 0          # the update on all CPUs too (rollouts take one); a sweep trial: its own
  normalize: true
  action_mode: offset
  max_offset: 0.15          # [rad]
  env_kwargs:
    randomization:
      gear_ratio_error: 0.15
  policy_kwargs:
    net_arch: [256, 256]
    log_std_init: -1.5      # exploration std 0.22: offsets of ~0.03 rad around feed-forward IK
  hyperparams:
    learning_rate: 0.0003
    n_steps: 128            # x 32 envs: 4096 steps per update
    batch_size: 1024
    n_epochs: 10
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    target_kl: 0.05
  lr_schedule: linear
  lr_final: 0.1
  max_minutes: 15           # time box
  eval_freq: 100000
  eval_episodes: 64
  checkpoint_freq: 500000
  final_eval_episodes: 100
