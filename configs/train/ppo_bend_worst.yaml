# ppo_bend_long with the precision of the worse tip error (reward.precision_worst) instead of that of their
# sum (reward.precision): with the gear ratios off, four spindles cannot null both tip errors, and the worse
# error's term rises along the success test's boundary. Its base is ppo_bend with ppo_bend_long's changes
# (a base's reward.precision could not be taken out). The base of ppo_bend_anneal (python train.py's default
# and the shipped bend) and ppo_bend_asym: a change here changes them.
UltraSpine/Bend-v3:
  base: ppo_bend            # everything else as there
  n_timesteps: 6000000
  env_kwargs:
    reward:
      precision_worst: 3.0  # on top of the env's own terms: exp(-max(e_rot/0.02, e_pos/0.005))
  max_minutes: 60           # time box
