# ppo_bend, longer and with the precision reward term: 6 M steps (the learning rate's schedule) in a
# 60-minute box. The base of ppo_bend_cubic, ppo_bend_smooth and ppo_bend_integral: a change here changes them.
UltraSpine/Bend-v3:
  base: ppo_bend            # everything else as there
  n_timesteps: 6000000
  env_kwargs:
    reward:
      precision: 3.0        # on top of the env's own terms: exp of minus the tip errors in threshold units
  max_minutes: 60           # time box
