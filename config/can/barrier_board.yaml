# The boom barrier's motor board behind its DBC file (driver: paper Sec. V-A, eq. (13); docs/interfaces.md).
# Read by robust_control_ros.can.config.load_bus_config('barrier_board').  On the virtual bus the simulated
# board of robust_control_ros.can.sim_board answers.  SI units, times in s.  PROPOSED values.
can:
  bus:
    interface: virtual
    channel: barrier
    bitrate: 250000             # bit/s: two frames (3 B, 8 B) per 10 ms load it to 9 %
  master:
    period: 0.01                # s: one mains half-wave T = 1/(2 f_mains), the barrier's control period
    feedback_timeout: 0.005     # s: the reply must come well inside the off part of the half-wave
    max_missed_cycles: 3
    enable_timeout: 0.1         # s
    stop_timeout: 0.5           # s
    on_fault: stop_all
  boards:
    - name: motor               # joint name of robust_control_ros.barrier.topics.JOINT_NAMES
      dbc: barrier_board.dbc
      command_message: BARRIER_CMD
      feedback_message: BARRIER_FB
      torque_constant: 0.07     # N m/A: k_t of config/barrier/params.yaml; effort = k_t i_a
      limits:
        duty: [0.0, 1.0]
      timeout: 0.05             # s without any reply
