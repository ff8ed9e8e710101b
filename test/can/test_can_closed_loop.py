"""Closed loops through the virtual bus: three simulated CiA 402 drives at 1 kHz for 1 s (CST), the drive's
own loops (CSV, CSP), and the barrier board at 100 Hz.

Each CAN loop is rebuilt without CAN from the same plant class and the same scaling: the drive samples at
the SYNC and applies the command of that SYNC over the next period, so the controller's command computed from
the feedback of cycle k acts over [t_{k+1}, t_{k+2}) — one period of delay — and every measurement and torque
is rounded to the drive's units.  The rebuilt loop must agree to rounding error: the bus adds nothing else.
Against the ideal lock-step loop (no delay, no rounding) the difference is bounded by the one-period delay:
|Δq| ≤ max|q̇| T plus two counts."""
import numpy as np
import pytest

from can_rig import drive_rig, drives_config, relaxed
from robust_control_ros.can.bridge import CanBridge
from robust_control_ros.can.config import load_bus_config
from robust_control_ros.can.sim_board import BarrierPlantAdapter, DcMotor, SimulatedBoard
from robust_control_ros.can.sim_drive import RigidJoints

J = np.array([1e-3, 2e-3, 1.5e-3])          # kg m^2
B = np.array([0.0, 1e-3, 0.0])              # N m s/rad
KP, KD = J * 2500.0, J * 90.0               # omega_n = 50 rad/s, zeta = 0.9
REF = np.array([0.2, -0.15, 0.1])           # rad, steps at t = 0
N = 1000                                    # 1 s at 1 kHz


def pd(positions, velocities):
    return KP * (REF - positions) - KD * velocities


@pytest.fixture(scope='module')
def can_run():
    """The PD loop over CAN: commands and feedback of every cycle."""
    from can_rig import fresh_channel
    config = relaxed(load_bus_config('ra_pkm_drives').with_channel(fresh_channel('closed_loop')))
    plant = RigidJoints(J, damping=B)
    with drive_rig(config, plant=plant) as (bridge, sim):
        fb = bridge.cycle([0.0, 0.0, 0.0])
        q, qd, u, complete = [fb.positions], [fb.velocities], [], []
        for _ in range(N):
            command = pd(fb.positions, fb.velocities)
            fb = bridge.cycle(command)
            u.append(command)
            q.append(fb.positions)
            qd.append(fb.velocities)
            complete.append(fb.complete)
        statuses = fb.devices
    return config, np.array(q), np.array(qd), np.array(u), complete, statuses


def test_the_loop_ran_1000_complete_cycles_without_a_fault(can_run):
    _, q, _, u, complete, statuses = can_run
    assert len(complete) == N and all(complete)
    assert all(s.fault is None and s.enabled and s.missed_cycles == 0 for s in statuses)
    assert np.max(np.abs(u)) < 1.0                       # within the drives' torque limit


def test_the_pd_loop_settles_on_the_steps(can_run):
    config, q, qd, _, _, _ = can_run
    res = config.drives[0].scaling.position_resolution
    assert np.all(np.abs(q[-1] - REF) <= 2 * res)
    assert np.all(np.abs(qd[-1]) < 1e-3)


def test_the_can_loop_is_the_delayed_quantised_loop_to_rounding(can_run):
    config, q, qd, u, _, _ = can_run
    s = config.drives[0].scaling
    plant = RigidJoints(J, damping=B)
    quantise = np.vectorize(lambda x: s.position(s.position_counts(x)))
    quantise_v = np.vectorize(lambda x: s.velocity(s.velocity_units(x)))
    quantise_t = np.vectorize(lambda x: s.torque(s.torque_units(x)))
    m = plant.measure()
    y, yd = quantise(m[:3]), quantise_v(m[3:])
    plant.step(np.zeros(3), 1e-3)
    q_ref, u_ref = [y], []
    for _ in range(N):
        command = pd(y, yd)
        m = plant.measure()
        y, yd = quantise(m[:3]), quantise_v(m[3:])
        plant.step(quantise_t(command), 1e-3)
        q_ref.append(y)
        u_ref.append(command)
    assert np.max(np.abs(np.array(q_ref) - q)) <= 1e-12
    assert np.max(np.abs(np.array(u_ref) - u)) <= 1e-9


def test_the_can_loop_differs_from_lock_step_by_one_period_of_motion(can_run):
    config, q, _, _, _, _ = can_run
    plant = RigidJoints(J, damping=B)
    q_ideal, qd_ideal = [], []
    for _ in range(N + 1):
        m = plant.measure()
        q_ideal.append(m[:3])
        qd_ideal.append(m[3:])
        plant.step(pd(m[:3], m[3:]), 1e-3)
    q_ideal, qd_ideal = np.array(q_ideal), np.array(qd_ideal)
    bound = np.max(np.abs(qd_ideal), axis=0) * 1e-3 + 2 * config.drives[0].scaling.position_resolution
    gap = np.max(np.abs(q_ideal - q), axis=0)
    assert np.all(gap <= bound)
    assert np.all(gap > 0.1 * bound)                     # the delay is really there


# ------------------------------------------------------------------ the drive's own loops
def test_csv_drive_reaches_the_commanded_speed(channel):
    with drive_rig(drives_config(channel, n=2, mode='csv'), plant=RigidJoints(1e-3, n=2)) as (bridge, sim):
        for _ in range(300):                               # 0.3 s = 15 time constants J / k_v
            fb = bridge.cycle([2.0, -1.0])
        res = bridge.config.drives[0].scaling.velocity_resolution
        assert fb.velocities == pytest.approx([2.0, -1.0], abs=2 * res + 1e-6)


def test_csp_drive_follows_a_ramp(channel):
    with drive_rig(drives_config(channel, n=1, mode='csp'), plant=RigidJoints(1e-3, n=1)) as (bridge, sim):
        rate, errors = 1.0, []
        for k in range(400):
            target = rate * 1e-3 * k
            fb = bridge.cycle([target])
            errors.append(target - fb.positions[0])
        # cascade k_p = 30 1/s on a P velocity loop: the ramp's steady lag is rate / k_p plus the SYNC delays
        assert abs(errors[-1] - rate / 30.0) < 0.01
        assert fb.devices[0].fault is None


# ------------------------------------------------------------------ the barrier board at 100 Hz
def _board_rig(channel, plant):
    config = relaxed(load_bus_config('barrier_board').with_channel(channel))
    board = SimulatedBoard(config.boards[0], config.bus, config.master.period, plant=plant)
    return config, board, CanBridge(config)


def speed_pi(omega_ref, kp=0.001, ki=0.03, T=0.01):
    state = {'integral': 0.0}

    def update(omega):
        e = omega_ref - omega
        state['integral'] += e * T
        return min(1.0, max(0.0, kp * e + ki * state['integral']))
    return update


def test_board_speed_loop_matches_the_delayed_quantised_loop(channel):
    config, board, bridge = _board_rig(channel, DcMotor())
    try:
        bridge.configure()
        bridge.activate()
        control = speed_pi(100.0)
        fb = bridge.cycle([0.0])
        omegas, efforts = [fb.velocities[0]], [fb.efforts[0]]
        for _ in range(100):                               # 1 s
            duty = control(fb.velocities[0])
            fb = bridge.cycle([duty])
            omegas.append(fb.velocities[0])
            efforts.append(fb.efforts[0])
        assert fb.devices[0].enabled and fb.devices[0].fault is None and fb.complete
    finally:
        bridge.shutdown()
        board.stop()
    assert abs(omegas[-1] - 100.0) < 0.5
    # rebuilt without CAN through the DBC's own rounding; effort = k_t i_a
    profile = board.profile
    motor, control = DcMotor(), speed_pi(100.0)

    def measured():
        f = profile.decode_feedback(profile.encode_feedback(*motor.measure(), ready=True, enabled=True, fault=False,
                                                            overcurrent=False, counter=0))
        return f.omega_m, 0.07 * f.i_a
    w, e = measured()
    motor.step(0.0, 0.01)
    ref_w, ref_e = [w], [e]
    for _ in range(100):
        duty = control(w)
        w, e = measured()
        motor.step(profile.decode_command(profile.encode_command(duty, True, False, 0)).duty, 0.01)
        ref_w.append(w)
        ref_e.append(e)
    assert np.max(np.abs(np.array(ref_w) - np.array(omegas))) <= 1e-9
    assert np.max(np.abs(np.array(ref_e) - np.array(efforts))) <= 1e-12
    assert max(efforts) > 0.01                             # the motor drew current


def test_the_barrier_plant_plugs_into_the_board(channel):
    from robust_control_ros.barrier.params import default_barrier_params
    from robust_control_ros.barrier.plant import BarrierPlant
    plant = BarrierPlantAdapter(BarrierPlant(default_barrier_params(), mode='paper_avg'))
    config, board, bridge = _board_rig(channel, plant)
    try:
        bridge.configure()
        bridge.activate()
        for _ in range(30):
            fb = bridge.cycle([0.6])
    finally:
        bridge.shutdown()
        board.stop()
    # the feedback of command number fb.cycle was sampled after the duties of the commands before it
    truth = BarrierPlant(default_barrier_params(), mode='paper_avg')
    duties = list(board.duties)[:fb.cycle - 1]
    for d in duties:
        truth.step(d)
    assert duties[-1] == pytest.approx(0.6, abs=1e-4) and duties[0] == 0.0      # settle cycle, then 0.6
    assert fb.positions[0] == pytest.approx(truth.measure().theta_m, abs=np.pi / 4096 + 1e-9)
    assert fb.positions[0] > 1.0 and fb.efforts[0] > 0.0       # opening: the motor turned, current flowed


def test_the_ra_pkm_plant_plugs_in_behind_three_drives(channel):
    """Three drives = the three actuated joints of one RA-PKM (the RA-PKM plant as it is): a joint
    PD holds the start pose plus small offsets; the rebuilt delayed, quantised loop agrees to rounding."""
    from robust_control_ros.ra_pkm.params import load_mechanism_params
    from robust_control_ros.ra_pkm.plant import RaPkmPlant
    params = load_mechanism_params()
    config = relaxed(load_bus_config('ra_pkm_drives').with_channel(channel))
    s = config.drives[0].scaling
    q_start = RaPkmPlant(params, (0.0, 0.0)).measure()[:3]
    target = q_start + np.array([0.01, -0.01, 0.005])
    kp, kd = 0.5, 0.02                                    # N m/rad, N m s/rad

    def law(q, qd):
        return kp * (target - q) - kd * qd
    with drive_rig(config, plant=RaPkmPlant(params, (0.0, 0.0))) as (bridge, sim):
        fb = bridge.cycle([0.0, 0.0, 0.0])
        q_can = [fb.positions]
        for _ in range(300):
            fb = bridge.cycle(law(fb.positions, fb.velocities))
            q_can.append(fb.positions)
        assert all(st.fault is None and st.enabled for st in fb.devices)
    plant = RaPkmPlant(params, (0.0, 0.0))
    pos = np.vectorize(lambda x: s.position(s.position_counts(x)))
    vel = np.vectorize(lambda x: s.velocity(s.velocity_units(x)))
    tq = np.vectorize(lambda x: s.torque(s.torque_units(x)))
    m = plant.measure()
    y, yd = pos(m[:3]), vel(m[3:])
    plant.step(np.zeros(3), 1e-3)
    q_ref = [y]
    for _ in range(300):
        c = law(y, yd)
        m = plant.measure()
        y, yd = pos(m[:3]), vel(m[3:])
        plant.step(tq(c), 1e-3)
        q_ref.append(y)
    assert np.max(np.abs(np.array(q_ref) - np.array(q_can))) <= 1e-12
    assert np.max(np.abs(np.array(q_can)[-1] - q_start)) > 1e-3          # the mechanism moved
