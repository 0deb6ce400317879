# ppo_bend_long with the env's cubic action curve: spindle speed a^3 * max_speed, the same top speed, but a
# command's small errors shrink near rest (a 0.1 bias turns a spindle at 0.001 of max_speed, not 0.1; the
# exploration std of 0.37 of the action is 0.05 of the full speed there).
UltraSpine/Bend-v3:
  base: ppo_bend_long       # everything else as there
  env_kwargs:
    action_curve: cubic
