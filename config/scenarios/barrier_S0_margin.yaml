# Scenario S0 with the braking-margin design: the plan keeps its soft current floor at 0.075 i_aM
# instead of the paper's 0.05 i_aM (`robust-control design barrier --current-floor 0.075`), which leaves
# the controller enough braking authority in the coasting phase for heavier, less damped or wind-pushed
# bars (docs/evaluation.md, "A braking margin in the plan").  t99 2.42 s instead of 2.24 s.
extends: barrier_S0
name: barrier_S0_margin
description: Nominal plant, design with a braking margin (current floor 0.075 i_aM), LMI (20, pi/6) gains.
reference:
  design: barrier/designs/braking_margin
