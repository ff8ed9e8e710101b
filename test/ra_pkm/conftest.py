"""Shared fixtures of the RA-PKM tests: the default mechanism and random consistent states in its workspace."""
import numpy as np
import pytest

from robust_control_ros.ra_pkm import kinematics as kin
from robust_control_ros.ra_pkm.params import load_mechanism_params


@pytest.fixture(scope='session')
def model():
    return load_mechanism_params()


@pytest.fixture(scope='session')
def p(model):
    return model.vector()


def random_states(p, n, seed=0, min_sine=0.3):
    """``n`` consistent states (x, ẋ, ẍ, q, q̇, q̈) with the EE inside the workspace, every |s_i| > min_sine."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        x = rng.uniform(-0.17, 0.17, 2)
        if not kin.reachable(p, x[0], x[1]):
            continue
        q = kin.inverse_kinematics(p, x)
        if np.min(np.abs(np.sin(q[3:]))) < min_sine:
            continue
        xd = rng.uniform(-0.3, 0.3, 2)
        xdd = rng.uniform(-1.0, 1.0, 2)
        F, _ = kin.ee_maps(p, q)
        qd = F @ xd
        qdd = F @ xdd + kin.acceleration_bias(p, q, qd)
        out.append((x, xd, xdd, q, qd, qdd))
    return out


@pytest.fixture(scope='session')
def states(p):
    return random_states(p, 200)
