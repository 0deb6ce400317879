# UltraSpine/Track-v3: the paper's four column spindles follow a reference (theta_x, theta_y)(t) of the pose family.
spine: paper              # configs/spine/<name>.yaml
cable_model: routed       # the prototype's cables: the spindles wind routed cables (docs/design.md §2)
layout: columns           # configs/actuation/<name>.yaml
task: track               # a reference (theta_x, theta_y)(t) to follow, psi = 0
control_dt: 0.02          # [s] control period (5 MuJoCo steps of the routed spine's 4 ms)
episode_duration: 5.0     # [s] the episode's length: the task truncates it here (250 control periods)
start: neutral            # default reset start: neutral | ik
observe_tensions: false   # the prototype has no force sensors
observe_scaled_errors: true  # the tip errors in units of the success thresholds, through tanh, too
workspace:
  theta_max: 0.15         # [rad per gap] |theta_x|, |theta_y| <= theta_max (exact IK feasible to 0.26)
  psi_max: 0.0            # [rad per gap]
success_orientation: 0.02 # [rad] tip orientation error for success
success_position: 0.005   # [m] tip position error for success
reward:                   # reward = sum of the signed terms, each in info["reward_<term>"]
  orientation: 1.0        # per rad of tip orientation error
  position: 10.0          # per m of tip position error
  effort: 0.01            # per mean squared action
  torque: 1.0             # per N m of motor torque above the limit, summed over spindles
  success: 1.0            # bonus while successful
randomization:            # all off here; training configs switch them on
  gear_ratio_error: 0.0   # relative error of each drum's ratio, uniform in +-value, per episode
  stiffness_spread: 0.0   # relative spread of each cable's K, uniform in +-value
  mass_spread: 0.0        # relative spread of each vertebra's mass and inertia
  damping_spread: 0.0     # relative spread of each cable's damping
track:                    # the reference to follow (ultra_spine_env.tasks.track)
  profile: random         # random (a spline from upright through waypoints) | bend_and_return (the MPC work's)
  waypoints: 2            # of a random reference, drawn in the workspace
  bend_amplitude: 0.12    # [rad per gap] largest theta_x of bend_and_return
  max_speed_fraction: 0.6 # a reference is slowed until its nominal spindle angles move at most 0.6 max_speed
  knot_spacing: 0.25      # [s] reachable poses solved this often, cubic splines between (0.3 mm off)
  preview: [0.1, 0.2, 0.4]  # [s] ahead: the reference's spindle angles then are in the observation
