# The ULTRA Spine as `ultra-spine design` chose it (docs/design-study.md): springs, pretension, drums and mass that
# hold Bend's workspace (|theta| <= 0.15 rad per gap, a 7 x 7 grid) within the parts' ratings, at the paper's 1.6 kg
# a vertebra. At every pose of the grid the spine is reached (the spindles' least-squares fit, inside their travel,
# rods apart) with every cable at least 2 N above its spring's initial tension and at most 0.81 of its rating; the
# spindles hold at most 0.99 N m (62 % below the motor's 2.586 N m); the drums' 1:2:3:4 are within 9 % of what the
# exact IK needs. Numbers not given here are the paper's (configs/spine/paper.yaml). Units: m, kg, N, s.
n_vertebrae: 5
edge_length: 0.20       # [m] the paper's tetrahedra
spacing: 0.0625         # [m] upright centroid spacing, 12.5 mm closer than the paper's (the study searched 55-85 mm)
mass: 1.6               # [kg] per vertebra: the paper's, 2 x its projected 0.8 kg (a lighter build has margin to spare)
stiffness: 1455.9       # [N/m] K of the vertical cables: music wire (ASTM A228) 0.028 in, 0.205 in OD (index 6.32),
                        # 20 active coils, initial tension 0.2 N; 0.87 in free, 1.59 in at its rating
spring_stiffnesses:     # [N/m] K per cable kind where it differs from `stiffness`
  saddle: 4599.0        # music wire 0.057 in, 0.355 in OD (index 5.23) in the tube's 0.375 in bore, 22.5 active coils,
                        # initial tension 3.7 N; 1.80 in free, 2.75 in at its rating (Table 3's tube: 5.5 in, two springs)
damping: 10.0           # [N s/m] NTRT's value (not in the paper)
q_min: 30.0             # [N/m] minimum force density of the inverse statics, the saddles' pretension: low, since the
                        # saddles carry the weight (20-78 N upright, up to 93 N over the workspace) against their rating
q_mins:                 # [N/m] per cable kind over q_min
  vertical: 360.0       # the actuated verticals pretensioned harder (5.6 N upright), so that the drums' mismatch
                        # leaves every one of them taut over the workspace
gravity: 9.81           # [m/s^2] along -z
cable_model: routed     # the prototype's cables (the envs' default)
rod_radius: 0.00635     # [m] Table 3's 0.5 in tubes
tension_limit: 300.0    # [N] the simulation's overload limit, far above any rating
spring_rating: 26.5     # [N] the vertical springs' rated load: 45 % of the wire's tensile strength in the
                        # Wahl-corrected body stress (Shigley ch. 10; Table 3's spring: 7.2 lbf against its 7.03)
spring_ratings:         # [N] per cable kind over spring_rating
  saddle: 114.6
layout: rated           # configs/actuation/rated.yaml, its drums and their radius (an env uses it unless given one)
