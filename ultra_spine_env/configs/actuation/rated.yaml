# The drums of the `rated` spine (configs/spine/rated.yaml, docs/design-study.md): the paper's four column spindles
# (columns.yaml) at the paper's 1:2:3:4, which with this spine's springs are within 9 % of what the exact IK needs at
# the workspace's edge (elongating and contracting cables alike; the paper's spine: 25 %), on drums of 11.5 mm: the
# workspace's farthest pose takes 94 % of the spindles' travel, and the largest holding torque is 0.99 N m.
name: rated
drum_radius: 0.0115       # [m] smallest drum radius X (the paper's Eq. 12: 0.01116)
motor:                    # at the spindle, as columns.yaml
  max_torque: 2.586       # [N m] Maxon EC 16 30 W + 157:1 at half current (paper §5.4): the current limit
  stall_torque: 5.172     # [N m] at full current
  no_load_speed: 24.0     # [rad/s]
  max_speed: 1.0          # [rad/s] spindle speed at action 1
spindles:
  - name: column_A
    travel: [-1.5, 1.5]   # [rad]
    windings:
      - {column: A, vertebra: 1, ratio: 1}
      - {column: A, vertebra: 2, ratio: 2}
      - {column: A, vertebra: 3, ratio: 3}
      - {column: A, vertebra: 4, ratio: 4}
  - name: column_B
    travel: [-1.5, 1.5]
    windings:
      - {column: B, vertebra: 1, ratio: 1}
      - {column: B, vertebra: 2, ratio: 2}
      - {column: B, vertebra: 3, ratio: 3}
      - {column: B, vertebra: 4, ratio: 4}
  - name: column_C
    travel: [-1.5, 1.5]
    windings:
      - {column: C, vertebra: 1, ratio: 1}
      - {column: C, vertebra: 2, ratio: 2}
      - {column: C, vertebra: 3, ratio: 3}
      - {column: C, vertebra: 4, ratio: 4}
  - name: column_D
    travel: [-1.5, 1.5]
    windings:
      - {column: D, vertebra: 1, ratio: 1}
      - {column: D, vertebra: 2, ratio: 2}
      - {column: D, vertebra: 3, ratio: 3}
      - {column: D, vertebra: 4, ratio: 4}
