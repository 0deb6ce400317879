# PPO from scratch on the env's own action (spindle speeds), gear ratios off by up to 15 % per drum
# (drawn anew each episode): the policy must compensate. The env and PPO's update on all CPUs (two runs at
# once on a 2-core machine: give each --set env_threads=1 --set torch_threads=1).
UltraSpine/BendTwist-v3:
  algo: ppo
  policy: MlpPolicy
  n_timesteps: 1500000
  n_envs: 32
  vec_env: native
  env_threads: 0            # all CPUs (a sweep trial: its own CPUs)
  torch_threads: 0          # the update on all CPUs too (rollouts take one); a sweep trial: its own
  normalize: true           # VecNormalize on observations, saved with the model
  env_kwargs:
    randomization:
      gear_ratio_error: 0.15
  policy_kwargs:
    net_arch: [256, 256]
    log_std_init: -1.0      # exploration std 0.37 of the full speed
  hyperparams:
    learning_rate: 0.0003
    n_steps: 128            # x 32 envs: 4096 steps per update
    batch_size: 1024
    n_epochs: 10
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    target_kl: 0.05
  lr_schedule: linear       # to 0.1 of the learning rate at n_timesteps
  lr_final: 0.1
  max_minutes: 10           # time box
  eval_freq: 100000         # [env steps] between held-out evaluations (eval/curve.jsonl)
  eval_episodes: 64         # the same validation episodes every round
  checkpoint_freq: 500000   # [env steps]
  final_eval_episodes: 100  # paired with both baselines at the end
