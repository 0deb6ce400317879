"""One design of the spine and what it holds: the design's variables (`Design`), the spine config and spindle
layout they make (`spine_config`, `layout_of`), and `evaluate`: the statics over a grid of the workspace against
the springs' ratings, the motor and the drums.

A design is the spine's vertebra mass, spacing and pretension (q_min), the springs of the vertical and saddle
cables (`springs.ExtensionSpring`, or a `springs.StatedSpring` such as Table 3's), a layout (`columns`,
`prototype`), its drum radius and the drum ratios of each spindle: the layout's own, Table 2's (columns), the
ratios `fit_ratios` fits to the design's own statics, or stated per spindle.

`evaluate` solves, at every pose of an n x n grid of |theta_x|, |theta_y| <= theta_max [rad per gap]:

- the exact inverse statics (`InverseStatics.solve`) and the reachable pose, where the spine settles with its
  spindles at the least-squares fit of those rest lengths (`SpineDesign.reachable_pose`: the envs' target), its
  cable tensions, its rods (MuJoCo's contacts) and the spindle angles against their travel;
- `InverseStatics.least_peak_tension` against each cable's rating: the smallest load factor (largest tension over
  rating) any tension set that holds the pose reaches, with the design's pretension and with cables just taut;
- the holding torque X sum_c G[c, s] T_c of each spindle at the reachable pose, against the motor's current limit
  (`max_torque`) and stall torque;

and the ratio mismatch the drums leave (`agents.paper.layouts.needed_ratios`: the largest relative difference of a
drum's ratio from the one the exact IK needs at the workspace's edge, elongating and contracting cables alike).

A pose is *held* when it is reached (an equilibrium near the fitted angles, inside the spindles' travel, rods
apart) and every cable's tension there lies between its spring's initial tension (just open: below it the coils
close, and a spring without initial tension must stay taut, T > 0), plus a slack margin, and its rating.
Units: m, kg, N, N/m, N m, rad.

This module gathers the names of three others: `variables` (the design's variables and their checks, the design files),
`spine` (the spine config and layout a design makes, its drum ratios and radius) and `workspace` (`evaluate` over
the workspace grid, the objectives).
"""

from .spine import (  # noqa: F401  (re-exported: the candidate's names, as before the split)
    base_layout,
    build,
    fit_ratios,
    kind_values,
    layout_ratios,
    mismatch,
    pretension_floor,
    sized_drum_radius,
    spine_config,
    with_ratios,
)
from .variables import (  # noqa: F401
    GRID,
    LAYOUTS,
    PAPER_DESIGN,
    PROJECTED_MASS,
    RATIO_CHOICES,
    SPRING_KINDS,
    TABLE2_RATIOS,
    THETA_MAX,
    Design,
    design_from_mapping,
    design_from_spine,
    spring_from_mapping,
)
from .workspace import (  # noqa: F401
    NEWTON_ITERATIONS,
    OBJECTIVES,
    evaluate,
    grid_poses,
    objectives_of,
    worst_objectives,
)
