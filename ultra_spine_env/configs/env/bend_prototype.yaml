# UltraSpine/BendPrototype-v3: Bend on the prototype's layout (§5.4: spindles on vertebrae 1 and 3, drums 1:1:2:3,
# configs/actuation/prototype.yaml), in the workspace its reachable poses span: beyond |theta| ~ 0.07 rad per gap the
# spindle angles that fit the exact IK leave the spine without an equilibrium or with its rods colliding
# (docs/paper.md, the layouts).
spine: paper              # configs/spine/<name>.yaml
cable_model: routed       # the prototype's cables: the spindles wind routed cables (docs/design.md §2)
layout: prototype         # configs/actuation/<name>.yaml
task: bend                # targets (theta_x, theta_y), psi = 0
control_dt: 0.02          # [s] control period (5 MuJoCo steps of the routed spine's 4 ms)
episode_duration: 5.0     # [s] the episode's length: the task truncates it here (250 control periods)
start: neutral            # default reset start: neutral | ik
observe_tensions: false   # the prototype has no force sensors
observe_scaled_errors: true  # the tip errors in units of the success thresholds, through tanh, too
workspace:
  theta_max: 0.06         # [rad per gap] |theta_x|, |theta_y| <= theta_max (every pose of a 9 x 9 grid reachable)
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
