"""A timing-friendly single controller update (configuration estimate + law + limit + signals) for benchmarks.

The brief's goal for one CTC update including the configuration estimate is ≤ 200 µs at 1 kHz. Use e.g.::

    import timeit
    from robust_control_ros.ra_pkm.timing import update_callable
    f = update_callable('ctc')
    n = 20000
    print(timeit.timeit(f, number=n) / n * 1e6, 'us')
"""
import numpy as np

from robust_control_ros.ra_pkm import kinematics as kin
from robust_control_ros.ra_pkm.controller_config import load_controller_config
from robust_control_ros.ra_pkm.controllers import RaPkmController
from robust_control_ros.ra_pkm.params import load_mechanism_params
from robust_control_ros.ra_pkm.trajectory import TriangleReference

__all__ = ['T_SAMPLE', 'update_callable']

#: A sample in the middle of the first segment of the reference triangle, s (in motion, away from rest).
T_SAMPLE = 1.8


def update_callable(mode='ctc', offset=(4e-3, 3e-3, -2e-3)):
    """A zero-argument function that runs one ``RaPkmController.update`` in ``mode``.

    The measurement is the reference configuration of the triangle at :data:`T_SAMPLE` plus encoder
    ``offset`` (rad). Every call starts the estimator cold from x^d (``reset()`` first), so all Gauss–Newton
    steps run: an upper bound of a running loop, where the warm start usually stops after one or two steps.
    Compilation happens here, not in the first timed call.
    """
    params = load_mechanism_params()
    controller = RaPkmController(params, load_controller_config({'mode': mode}))
    reference = TriangleReference()(T_SAMPLE)
    p = params.vector()
    q = kin.inverse_kinematics(p, reference[:2])
    F, _ = kin.ee_maps(p, q)
    qd = F @ reference[2:4]
    measurement = np.concatenate((q[:3] + np.asarray(offset, float), qd[:3]))
    controller.update(T_SAMPLE, measurement, reference)

    def one_update():
        controller.reset()      # cold start each call: the estimator iterates from x^d as at a first sample
        return controller.update(T_SAMPLE, measurement, reference)

    one_update()
    return one_update
