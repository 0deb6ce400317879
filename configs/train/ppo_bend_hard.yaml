# ppo_bend on harder hardware: gear ratios off by up to 30 % per drum, springs and masses spread by 20 %,
# drawn anew each episode, where the nominal model's Jacobian is further off; and noisy sensors (1 mm and
# 2 mrad per vertebra pose, 1 mrad per encoder: the ids' v2 added a std of 0.001 to every entry instead).
UltraSpine/Bend-v3:
  base: ppo_bend            # everything else as there
  n_timesteps: 4000000
  env_kwargs:
    randomization:
      gear_ratio_error: 0.3
      stiffness_spread: 0.2
      mass_spread: 0.2
    sensors:
      pose: {position_std: 0.001, orientation_std: 0.002}
      spindles: {std: 0.001}
  max_minutes: 30           # time box
