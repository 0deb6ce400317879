# sac_bend_long on SBX (SB3's JAX version: `pip install 'ultra-spine-env[sbx]'`): the same env, network and
# hyperparameters, with a constant learning rate. JAX takes every CPU the process may use (its threads follow
# the process's CPU affinity, not torch_threads).
UltraSpine/Bend-v3:
  base: sac_bend_long       # everything else as there
  algo: sbx_sac
  n_timesteps: 3000000
  lr_schedule: constant     # SBX builds its optimisers with a constant learning rate
