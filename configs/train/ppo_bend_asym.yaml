# ppo_bend_worst with an asymmetric critic: the critic also sees the episode's drawn gear ratios (the
# privileged observation entry gear_ratio_error), the actor has them zeroed (agents/training/policies.py).
# Each episode's hardware is drawn anew (+-15 % per drum), and a policy that cannot see it cannot tell a
# hard episode from a badly played one; a critic that sees it gives advantages without that spread.
UltraSpine/Bend-v3:
  base: ppo_bend_worst      # everything else as there
  critic_only: [gear_ratio_error]  # the actor acts on what a real spine measures
  env_kwargs:
    observe_gear_ratio_error: true  # privileged: for the critic only
