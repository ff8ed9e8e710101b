"""Shared records of the estimation tests: one S1-style locked-rotor record and one S2a-style staircase."""
import numpy as np
import pytest

from robust_control_ros.estimation.rig import RigMotor, random_steps, simulate_rig, staircase

TS = 0.5e-3
S1_MOTOR = RigMotor(R_a=2.0, L_a=4.0e-3, k_t=0.08)
S2_MOTOR = RigMotor(R_a=2.0, L_a=4.0e-3, k_t=0.08, J=2.0e-4, b=1.0e-3)
S2_LEVELS = (4, 8, 12, 16, 20, 16, 12, 8, 4, 10, 18, 6)


def s1_voltage(seed=0, duration=2.0):
    return random_steps(np.random.default_rng(seed), 2.0, 12.0, (5e-3, 10e-3, 20e-3), duration, TS)


@pytest.fixture(scope='package')
def s1_record():
    """S1: locked rotor, Δ = 0.15 ms, σ_i = σ_u = 0.02."""
    return simulate_rig(S1_MOTOR, s1_voltage(), TS, setup='locked', delay=1.5e-4,
                        noise={'current': 0.02, 'voltage': 0.02}, seed=11)


@pytest.fixture(scope='package')
def s2_record():
    """S2a: first-order data, Δ = 0.15 ms, σ_ω = 0.5 rad/s, σ_u = 0.02 V."""
    return simulate_rig(S2_MOTOR, staircase(S2_LEVELS, 0.25, TS), TS, setup='free', model='first_order',
                        delay=1.5e-4, noise={'speed': 0.5, 'voltage': 0.02}, seed=12)
