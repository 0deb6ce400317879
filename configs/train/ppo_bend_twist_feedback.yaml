# PPO on UltraSpine/BendTwist-v3 as a residual on ik_feedback (agents/controllers/action_modes.py): the
# policy adds up to +-0.15 rad to the feedback baseline's spindle command, so it starts as ik_feedback and
# learns what the integral feedback misses (gear-ratio error up to 15 % per drum, drawn anew each episode).
# The shipped agents/pretrained/bend_twist was trained by `python train.py --config` this file.
UltraSpine/BendTwist-v3:
  algo: ppo
  policy: MlpPolicy
  n_timesteps: 160000
  n_envs: 2
  vec_env: native
  normalize: true
  action_mode: feedback_offset
  max_offset: 0.15          # [rad]
  env_kwargs:
    randomization:
      gear_ratio_error: 0.15
    reward:
      success: 5.0          # per step while successful (env default 1): precision over speed
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -2.0      # exploration std 0.14: residuals of ~0.04 rad around ik_feedback
  hyperparams:
    learning_rate: 0.0002
    n_steps: 1024
    batch_size: 512
    n_epochs: 10
    gamma: 0.98
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    target_kl: 0.03        # stop an update early when the policy moves too far
  eval_freq: 20000
  eval_episodes: 10
  checkpoint_freq: 20000
  final_eval_episodes: 100
