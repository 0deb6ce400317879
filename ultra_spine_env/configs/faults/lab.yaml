# The robot as a lab meets it (faults="lab"): an overlay of env-config keys, laid over the env config and under
# the keys given to gym.make. Each value's reason: docs/faults.md.
randomization:
  gear_ratio_error: 0.15        # drums cut and assembled by hand: each ratio within +-15 % of its nominal
  eyelet_friction_spread: 0.5   # each eyelet's coefficient within +-50 % of eyelet_friction
  actuation_delay: 0.04         # [s] the motor driver and the control loop: 0 to 40 ms, drawn per episode
  stiffness_spread: 0.05        # springs from one batch: each K within +-5 %
  mass_spread: 0.05             # vertebrae of printed and cut parts: each mass within +-5 %
eyelet_friction: 0.15           # PTFE or Delrin eyelets on steel cable (dry: 0.1-0.2)
sensors:
  pose:                         # a motion-capture system on a 0.2 m body
    position_std: 0.0005        # [m] 0.5 mm per coordinate
    orientation_std: 0.002      # [rad] 2 mrad per axis (markers 0.1 m apart at 0.1-0.2 mm each)
    latency: 0.01               # [s] the camera frame and its processing
    rate: 100.0                 # [Hz] the cameras' frame rate
  velocity:
    estimator: poses            # no velocity sensor: finite differences of the measured poses
    cutoff: 10.0                # [Hz] a first-order low-pass against the differences' noise
  spindles:
    std: 0.001                  # [rad] the encoders behind the 157:1 gearbox
