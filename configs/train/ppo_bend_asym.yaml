# ppo_bend_worst with an asymmetric critic: the critic also sees the episode's drawn gear ratios (the
# privileged observation entry gear_ratio_error), the actor has them zeroed (ultra_spine_agents/policies.py).
# Each episode's hardware is drawn anew (+-15 % per drum), and a policy that cannot see it cannot tell a
# hard episode from a badly played one; a critic that sees it gives advantages without that spread.
UltraSpine/Bend-v0:
  algo: ppo
  policy: MlpPolicy
  n_timesteps: 6000000
  n_envs: 32
  vec_env: native
  env_threads: 0            # all CPUs (a sweep trial: its own CPUs)
  torch_threads: 0          # the update on all CPUs too (rollouts take one); a sweep trial: its own
  normalize: true           # VecNormalize on observations, saved with the model
  critic_only: [gear_ratio_error]  # the actor acts on what a real spine measures
  env_kwargs:
    observe_gear_ratio_error: true  # privileged: for the critic only
    randomization:
      gear_ratio_error: 0.15
    reward:
      precision_worst: 3.0  # on top of the env's own terms: exp(-max(e_rot/0.02, e_pos/0.005))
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
  max_minutes: 60           # time box
  eval_freq: 100000         # [env steps] between held-out evaluations (eval/curve.jsonl)
  eval_episodes: 64         # the same validation episodes every round
  checkpoint_freq: 500000   # [env steps]
  final_eval_episodes: 100  # paired with both baselines at the end
