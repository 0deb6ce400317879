# The ULTRA Spine as `ultra-spine design` chose it (docs/design-study.md): springs, pretension, drums and mass that
# hold Bend's workspace (|theta| <= 0.15 rad per gap, a 7 x 7 grid) within the parts' ratings. Each pose of the grid
# is reached (the spindles' fit, inside their travel, rods apart) with every cable at least 2.0 N taut and at most
# 0.82 of its spring's rating; the spindles hold at most 0.99 N m (62 % below the motor's 2.586 N m); the drums'
# 1:2:3:4 are within 7 % of what the exact IK needs. Numbers not given here are the paper's
# (configs/spine/paper.yaml). Units: m, kg, N, s.
n_vertebrae: 5
edge_length: 0.20       # [m] the paper's tetrahedra
spacing: 0.0625         # [m] upright centroid spacing, 12.5 mm closer than the paper's (the study searched 55-85 mm)
mass: 1.55              # [kg] per vertebra: what these springs hold, 1.94 x the paper's projected 0.8 kg (the
                        # paper's 1.6 kg is a factor of 2); a lighter build has more margin on every spring
stiffness: 1710.9       # [N/m] K of the vertical cables: music wire (ASTM A228) 0.016 in, 0.098 in OD (index 5.125),
                        # 18.25 active coils, no initial tension (open coils); 0.43 in free, 0.69 in at its rating
spring_stiffnesses:     # [N/m] K per cable kind where it differs from `stiffness`
  saddle: 4943.8        # music wire 0.056 in, 0.354 in OD (index 5.32) in the tube's 0.375 in bore, 19.5 active
                        # coils, open coils; 1.61 in free, 2.48 in at its rating (Table 3's tube: 2.75 in a spring)
damping: 10.0           # [N s/m] NTRT's value (not in the paper)
q_min: 40.0             # [N/m] minimum force density of the inverse statics, the saddles' pretension: low, since the
                        # saddles carry the weight (19-75 N upright, up to 90 N over the workspace) against their rating
q_mins:                 # [N/m] per cable kind over q_min
  vertical: 340.0       # the actuated verticals pretensioned harder (5.3 N upright), so that the drums' 7 %
                        # mismatch leaves every one of them taut over the workspace
gravity: 9.81           # [m/s^2] along -z
cable_model: routed     # the prototype's cables (the envs' default)
rod_radius: 0.00635     # [m] Table 3's 0.5 in tubes
tension_limit: 300.0    # [N] the simulation's overload limit, far above any rating
spring_rating: 11.0     # [N] the vertical springs' rated load: 45 % of the wire's tensile strength in the
                        # Wahl-corrected body stress (Shigley ch. 10; Table 3's spring: 7.2 lbf against its 7.03)
spring_ratings:         # [N] per cable kind over spring_rating
  saddle: 109.5
layout: rated           # configs/actuation/rated.yaml, its drums and their radius (an env uses it unless given one)
