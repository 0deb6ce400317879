# ppo_bend_anneal (python train.py's default) with a memory and a critic that sees the hardware: the actor
# also sees the last 10 control steps (0.2 s) of spindle angles, tip errors and its own actions (the env's
# `history` entry), from which it can identify the drawn gear ratios; the critic also sees those ratios
# (`gear_ratio_error`, privileged: the actor's input has it zeroed). Issue 32's history-PPO study; the base
# of ppo_bend_distill.
UltraSpine/Bend-v3:
  base: ppo_bend_anneal     # everything else as there
  env_kwargs:
    observe_history: 10     # [control steps]
    observe_gear_ratio_error: true
  critic_only: [gear_ratio_error]
  final_eval_episodes: 200  # paired with both baselines and the oracle at the end
