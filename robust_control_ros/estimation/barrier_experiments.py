"""The barrier's identification experiments of [BB] §IV-B / Fig. 5, run on the rig simulator.

* :func:`locked_rotor_steps` — voltage steps with the rotor locked (electrical test, eq. 10–11);
* :func:`gearmotor_staircase` — the staircase of voltage steps on the free gear-motor (Fig. 5 left, the
  data of eq. 12; the staircase levels of scenario S2, each held ≥ 4 τ_m);
* :func:`duty_staircase` — the validation of Fig. 5 right: a staircase of duty cycles δ through the
  product's driver on the barrier plant itself, to compare the plant with a model built from identified
  parameters.

The acquisition is that of [BB]: 2 kHz (20× the 100 Hz controller), delay Δ, white noise of the sizes of
the scenarios (σ_i = 0.02 A, σ_u = 0.02 V, σ_ω = 0.5 rad/s).
"""
import numpy as np

from robust_control_ros.estimation.rig import RigMotor, random_steps, simulate_rig, staircase

__all__ = ['SAMPLE_TIME', 'DELAY', 'NOISE', 'STAIRCASE_LEVELS', 'locked_rotor_steps', 'gearmotor_staircase',
           'duty_staircase']

#: Acquisition of [BB] §IV-B as the package assumes it (2 kHz inferred, delay its choice): sample time (s) and
#: delay (s).
SAMPLE_TIME = 0.5e-3
DELAY = 0.15e-3
#: Sensor noise of scenarios S1/S2 (A, V, rad/s).
NOISE = {'current': 0.02, 'voltage': 0.02, 'speed': 0.5}
#: Staircase of scenario S2 (V), 0.25 s per level.
STAIRCASE_LEVELS = (4.0, 8.0, 12.0, 16.0, 20.0, 16.0, 12.0, 8.0, 4.0, 10.0, 18.0, 6.0)


def locked_rotor_steps(params, *, seed=0, sample_time=SAMPLE_TIME, delay=DELAY, duration=2.0, levels=(2.0, 10.0),
                       dwells=(5e-3, 10e-3, 20e-3), noise=None):
    """Record of the locked-rotor test: random voltage levels in ``levels`` (V), dwells from ``dwells`` (s).

    Parameters
    ----------
    params : BarrierParams
        The (true) barrier whose gear-motor is on the rig.

    Returns
    -------
    dict
        Rig record (keys of the barrier plant_state, see :func:`~robust_control_ros.estimation.rig.simulate_rig`).
    """
    rng = np.random.default_rng(seed)
    u = random_steps(rng, levels[0], levels[1], dwells, duration, sample_time)
    return simulate_rig(RigMotor.from_barrier(params), u, sample_time, setup='locked', delay=delay,
                        noise=NOISE if noise is None else noise, seed=seed + 1000)


def gearmotor_staircase(params, *, seed=0, sample_time=SAMPLE_TIME, delay=DELAY, levels=STAIRCASE_LEVELS,
                        dwell=0.25, noise=None, model='full'):
    """Record of the free gear-motor on a staircase of voltage steps (Fig. 5 left), boom uncoupled."""
    u = staircase(levels, dwell, sample_time)
    return simulate_rig(RigMotor.from_barrier(params), u, sample_time, setup='free', model=model, delay=delay,
                        noise=NOISE if noise is None else noise, seed=seed + 2000)


def duty_staircase(params, *, levels=(0.30, 0.45, 0.38, 0.50, 0.42), dwell=0.4, mode='switched'):
    """Open-loop duty staircase on the barrier plant (Fig. 5 right): per-period speed and mean current.

    Parameters
    ----------
    params : BarrierParams
    levels : sequence of float
        Duty cycles, each held ``dwell`` seconds.
    mode : str
        Driver model of :class:`~robust_control_ros.barrier.plant.BarrierPlant`.

    Returns
    -------
    dict
        ``t``, ``delta``, ``omega_m``, ``i_mean``, ``theta_bar`` per 10 ms period.
    """
    from robust_control_ros.barrier.plant import BarrierPlant
    plant = BarrierPlant(params, mode=mode)
    per = int(round(dwell / plant.T))
    delta = np.repeat(np.asarray(levels, dtype=float), per)
    out = {k: np.zeros(delta.size) for k in ('t', 'delta', 'omega_m', 'i_mean', 'theta_bar')}
    for k, d in enumerate(delta):
        r = plant.step(d)
        out['t'][k], out['delta'][k], out['omega_m'][k] = r.t, d, r.omega_m
        out['i_mean'][k], out['theta_bar'][k] = r.i_mean, r.theta_bar
    return out
