# ppo_bend_anneal on a GPU: the spines as the worlds of one MuJoCo Warp model on the device (vec_env warp, the
# warp extra), SB3's PPO with its update on the same device. 1024 envs x 32 steps = 32768 steps per update
# (8 x ppo_bend's), cut into 8 minibatches; the rest (the drawn gear ratios, the reward, the schedule) is
# ppo_bend_anneal's. Not tuned on a GPU yet (docs/benchmarks.md, "MuJoCo Warp"); on a machine without one,
# --set device=cpu runs the same kernels on Warp's CPU device (slowly: a check, not a training).
UltraSpine/Bend-v3:
  base: ppo_bend_anneal     # everything else as there
  vec_env: warp
  device: cuda
  n_envs: 1024
  n_timesteps: 10000000
  hyperparams:
    n_steps: 32             # x 1024 envs: 32768 steps per update
    batch_size: 4096
  max_minutes: 30           # time box
