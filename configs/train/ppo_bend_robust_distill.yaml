# The lab's robot (faults="lab"; docs/faults.md) learned from a privileged expert: DAgger from
# oracle_filtered (ik_filtered's law around each episode's oracle angles, with its true actuation delay; it
# meets every target the oracle reaches) into an actor whose input is what the sensors measure, with the 0.2 s
# history of spindle angles, tip errors and its own actions (from which it must tell the drawn hardware and
# the delay); then PPO fine-tunes. ppo_bend_distill's recipe on the preset. Issue 38's robust policy.
UltraSpine/Bend-v3:
  base: ppo_bend_distill    # everything else as there (history 10, the critic's gear ratios)
  env_kwargs:               # merged into the base's (its gear_ratio_error 0.15 is the preset's too)
    faults: lab
  distill:
    teacher: oracle_filtered
  max_minutes: 45           # time box
  final_eval_episodes: 200
