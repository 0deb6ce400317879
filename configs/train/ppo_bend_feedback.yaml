# PPO on UltraSpine/Bend-v3 as a residual on ik_feedback (agents/controllers/action_modes.py): the policy
# adds up to +-0.1 rad to the feedback baseline's spindle command, so it starts as ik_feedback and learns
# what the integral feedback misses (gear-ratio error up to 15 % per drum, drawn anew each episode).
UltraSpine/Bend-v3:
  algo: ppo
  policy: MlpPolicy
  n_timesteps: 1500000
  n_envs: 16
  vec_env: native
  env_threads: 0            # all CPUs (a sweep trial: its own CPUs)
  torch_threads: 0          # the update on all CPUs too (rollouts take one); a sweep trial: its own
  normalize: true
  action_mode: feedback_offset
  max_offset: 0.1           # [rad]: small (docs/training.md, residuals)
  env_kwargs:
    randomization:
      gear_ratio_error: 0.15
    reward:
      success: 5.0          # per step while successful (env default 1): precision over speed
  policy_kwargs:
    net_arch: [256, 256]
    log_std_init: -2.0      # exploration std 0.14: residuals of ~0.01 rad around ik_feedback
  hyperparams:
    learning_rate: 0.0002
    n_steps: 256            # x 16 envs: 4096 steps per update
    batch_size: 1024
    n_epochs: 10
    gamma: 0.98
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    target_kl: 0.03        # stop an update early when the policy moves too far
  lr_schedule: linear
  lr_final: 0.1
  max_minutes: 25           # time box
  eval_freq: 100000
  eval_episodes: 64
  checkpoint_freq: 250000
  final_eval_episodes: 100
