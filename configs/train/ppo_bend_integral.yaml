# ppo_bend_long with an integrator in the observation: the spindle correction (the tip error mapped to
# spindle angles by the nominal Jacobian at the target) and its time integral, taken while the tip is within
# 3 success thresholds, as ik_feedback's correction integrates the remaining error.
UltraSpine/Bend-v3:
  base: ppo_bend_long       # everything else as there
  env_kwargs:
    observe_spindle_correction: true
    observe_correction_integral: true
