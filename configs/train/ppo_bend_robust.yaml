# The lab's robot (faults="lab": gear-ratio error 0.15, eyelet friction, an actuation delay of up to 40 ms, a
# motion-capture system's noise, latency and rate, stiffness and mass spreads; docs/faults.md): a residual on
# ik_filtered (action_mode filtered_offset; a zero action is ik_filtered itself, the best model-based
# controller there), with the 0.2 s history in the actor's input (from which it can tell the drawn hardware)
# and a critic that also sees the drawn gear ratios (privileged: the actor's input has them zeroed). PPO
# from the residual's zero, with a small exploration std. Issue 38's robust policy (agents/pretrained/bend_robust).
UltraSpine/Bend-v3:
  base: ppo_bend_feedback   # everything else as there
  action_mode: filtered_offset
  max_offset: 0.05          # [rad]: ik_filtered's misses are a few mrad off (docs/faults.md)
  n_envs: 32
  env_kwargs:              # merged into the base's (its gear_ratio_error 0.15 is the preset's too)
    faults: lab
    observe_history: 10       # [control steps]
    observe_gear_ratio_error: true
  critic_only: [gear_ratio_error]
  policy_kwargs:
    net_arch: [256, 256]
    log_std_init: -1.5      # exploration std 0.22 of max_offset: about 0.01 rad
  hyperparams:
    n_steps: 128            # x 32 envs: 4096 steps per update
  n_timesteps: 3000000
  max_minutes: 45           # time box
  eval_episodes: 64
  final_eval_episodes: 200
