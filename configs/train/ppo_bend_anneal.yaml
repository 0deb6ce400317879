# ppo_bend_worst with its learning-rate schedule fitted to the time box: linear from 3e-4 down to 0.05 of it
# over 3.8 M env steps, so that the schedule ends inside the box.
UltraSpine/Bend-v3:
  base: ppo_bend_worst      # everything else as there
  n_timesteps: 3800000
  lr_final: 0.05            # the linear schedule ends at 0.05 of the learning rate
  max_minutes: 45           # time box (the schedule ends first here)
