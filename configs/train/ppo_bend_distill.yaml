# ppo_bend_history started from an expert: DAgger from oracle_feedback (a privileged controller: ik_feedback's
# law around the best static spindle angles of each episode's drawn hardware, which it reads) into the
# actor, whose input (the observation with its 0.2 s history, without the gear ratios) must identify the
# hardware; the critic fits the returns meanwhile. Then PPO fine-tunes from there with a smaller step.
# Issue 32's teacher-student study (agents/training/distill.py).
UltraSpine/Bend-v3:
  base: ppo_bend_history    # everything else as there
  distill:
    teacher: oracle_feedback
    n_timesteps: 1500000    # env steps of DAgger (they count in n_timesteps)
    expert_share: 1.0       # the expert drives every episode at first ...
    expert_share_steps: 300000  # ... and none from 300k env steps on
    gradient_steps: 200     # per rollout of 250 steps x 32 envs
    batch_size: 1024
    learning_rate: 0.0005
    buffer_size: 400000
    log_std: -2.0           # PPO's exploration std from there: 0.14 of full speed
  n_timesteps: 3800000
  hyperparams:
    learning_rate: 0.0001   # the fine-tune's step, falling linearly to lr_final of it
