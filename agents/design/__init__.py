"""The design study (`ultra-spine design`, docs/design-study.md): which springs, pretension, drums and vertebra mass
make a spine that holds its workspace within its parts' ratings.

- `springs`: music wire extension springs by the standard formulas (stiffness, rated load, initial tension, length)
  and the tube they must fit;
- `candidate`: one design's variables, its spine config and layout, and its evaluation over the workspace grid;
- `ratios`: the drum ratios the statics need, fitted, beside the paper's Table 2 and 1:2:3:4;
- `study`: the Optuna multi-objective search (here, in processes or on Ray), the Pareto front and the choice;
- `report`: the front as markdown and a figure, the chosen design as a spine config and layout.
"""
