# Three CiA 402 drives on the RA-PKM's actuated base joints (mechanism and motors:
# config/ra_pkm/params.yaml).  Read by robust_control_ros.can.config.load_bus_config('ra_pkm_drives').
# On the virtual bus the simulated drives of robust_control_ros.can.sim_drive answer; on hardware set
# interface: socketcan, channel: can0 and the EDS/DCF of the real drives.  SI units, times in s.
# Every value is PROPOSED (the chapter names no drives).
#
# Bus load at 1 kHz, 1 Mbit/s: SYNC + 3 x (RPDO1 4 B + TPDO1 8 B + TPDO2 4 B) = 854 bits per cycle without
# stuff bits (85 %), 1030 with the worst-case stuff bits (103 %): three drives at 1 kHz are at the edge of a
# real 1 Mbit/s bus (robust_control_ros.can.config.bus_load).
can:
  bus:
    interface: virtual
    channel: ra_pkm
    bitrate: 1000000            # bit/s
  master:
    period: 0.001               # s: the controller's Ts (config/ra_pkm/controller.yaml), the SYNC period
    feedback_timeout: 0.0008    # s after the SYNC
    max_missed_cycles: 3
    enable_timeout: 0.1         # s
    stop_timeout: 0.5           # s
    on_fault: stop_all          # the three drives move one end-effector: one fault stops all three
  drives:
    - name: actuator_1          # joint names of robust_control_ros.ra_pkm.topics.JOINT_NAMES
      node_id: 1
      eds: sim_drive.eds
      mode: cst                 # the RA-PKM controller commands torques
      scaling: &scaling
        counts_per_rev: 131072  # 17-bit absolute encoder: 48 urad per count
        gear_ratio: 1           # direct drive (config/ra_pkm/params.yaml)
        rated_torque: 0.086     # N m: Maxon RE30 nominal torque 85.6 mN m (catalogue, from memory) in whole mN m
        velocity_unit: counts_per_s
        position_offset: 0.0    # rad: absolute encoder zero = joint zero
      limits: &limits
        position: [-pi, pi]     # rad
        velocity: 50.0          # rad/s
        torque: 1.0             # N m: about the RE30 stall torque (from memory); 11628 per mille of rated
      heartbeat: &heartbeat
        producer: 0.02          # s, 0x1017
        consumer: 0.1           # s, the bridge's watchdog
      quick_stop_option: 2      # stop on the quick-stop ramp, then SWITCH ON DISABLED
    - name: actuator_2
      node_id: 2
      eds: sim_drive.eds
      mode: cst
      scaling: *scaling
      limits: *limits
      heartbeat: *heartbeat
      quick_stop_option: 2
    - name: actuator_3
      node_id: 3
      eds: sim_drive.eds
      mode: cst
      scaling: *scaling
      limits: *limits
      heartbeat: *heartbeat
      quick_stop_option: 2
