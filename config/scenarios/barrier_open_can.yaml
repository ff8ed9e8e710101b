# barrier_open through the CAN bridge (docs/interfaces.md): barrier_controller -> can_bridge -> virtual CAN -> the
# DBC motor board (config/can/barrier_board.yaml, barrier_board.dbc) -> the same switched barrier plant.
# The board samples at each command frame and drives the period with that frame's duty, so the duty computed
# from the measurement of t_k drives [t_k+1, t_k+2): one period (10 ms) of delay against plant_simulator, whose
# reply arrives within the half-wave; the DBC quantises delta to 1/1000 (0.1 %), theta_m to 2 pi/4096.
extends: barrier_open
name: barrier_open_can
description: Nominal opening through the DBC motor board on the virtual CAN bus (one period of delay).
can: {config: barrier_board.yaml, simulate: true}
