# The buildable spine (spine="rated": ultra_spine_env/configs/spine/rated.yaml, the design study's chosen
# design; docs/design-study.md): a residual on ik_feedback (action_mode feedback_offset, a zero action is
# ik_feedback itself, whose sway damping scales with the rated spine's faster sway: sway_damping_for),
# trained with PPO on the rated spine with the README's gear-ratio error 0.15. Issue 40's policy on the
# chosen design (agents/pretrained/bend_rated).
UltraSpine/Bend-v3:
  base: ppo_bend_feedback   # everything else as there
  env_kwargs:               # merged into the base's (gear_ratio_error 0.15, the success reward)
    spine: rated
  n_timesteps: 1500000      # its validation success levels off by 0.3 M (a first 3 M-step run)
  max_minutes: 45           # time box
  final_eval_episodes: 200
