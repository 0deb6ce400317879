# sac_bend, longer and with ppo_bend_long's precision reward term: a 60-minute box, a replay buffer of 1 M
# steps and the learning rate's linear schedule over 1 M steps. The base of sbx_sac_bend_long.
UltraSpine/Bend-v3:
  base: sac_bend            # everything else as there
  n_timesteps: 1000000
  env_kwargs:
    reward:
      precision: 3.0        # on top of the env's own terms
  hyperparams:
    buffer_size: 1000000
  lr_schedule: linear       # to 0.1 of the learning rate at n_timesteps
  lr_final: 0.1
  max_minutes: 60           # time box
