# ppo_bend_long with the last action in the observation and a cost on its changes, against the hunting of
# a command that should be zero.
UltraSpine/Bend-v3:
  base: ppo_bend_long       # everything else as there
  env_kwargs:
    observe_last_action: true  # the policy sees the command it gave
    reward:
      action_rate: 0.5      # costs 0.5 per unit of mean squared change of the action from one step to the next
  max_minutes: 75           # time box
