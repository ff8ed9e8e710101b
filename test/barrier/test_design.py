"""Design artifacts: saved and loaded intact, refused for other parameters or when tampered with."""
import dataclasses
import json

import numpy as np
import pytest

from robust_control_ros.barrier.design import (BarrierDesign, check_design_params, load_design, params_hash,
                                               save_design)
from robust_control_ros.barrier.params import default_barrier_params
from robust_control_ros.barrier.reference import BarrierReference
from robust_control_ros.errors import ConfigError


@pytest.fixture
def design():
    params = default_barrier_params()
    reference = BarrierReference.rest_to_rest(params, t_move=3.5, duration=5.0)
    gains = [{'alpha_decay': 20.0, 'theta_sector': np.pi / 6, 'rho': 40.0, 'robust': 'paper', 'k_p': 6.8059,
              'k_d': 0.3257, 'gamma': 54.27, 'hinf_norm': 28.29, 'poles': [[-28.15, 12.5], [-28.15, -12.5]],
              'status': 'optimal', 'solve_time_s': 0.01}]
    return BarrierDesign(params=params, reference=reference, i_a=np.zeros(len(reference)), gains=gains,
                         ocp={'status': 'Solve_Succeeded', 'iterations': 50, 'cost': 1.737e4, 'solve_time_s': 1.0,
                              'build_time_s': 0.5, 'theta_ub': True})


def test_params_hash_is_stable_and_sensitive():
    params = default_barrier_params()
    assert params_hash(params) == params_hash(default_barrier_params())
    assert params_hash(params) != params_hash(dataclasses.replace(params, R_a=0.8000001))
    assert params_hash(params).startswith('sha256:')


def test_round_trip(design, tmp_path):
    save_design(design, tmp_path / 'd')
    loaded = load_design(tmp_path / 'd')
    assert loaded.params == design.params
    assert loaded.params_hash == design.params_hash
    np.testing.assert_array_equal(loaded.reference.omega_m, design.reference.omega_m)
    np.testing.assert_array_equal(loaded.reference.u_ff, design.reference.u_ff)
    assert loaded.gains_for(20.0, np.pi / 6) == (6.8059, 0.3257)


def test_unknown_design_point_lists_the_available_ones(design):
    with pytest.raises(ConfigError) as info:
        design.gains_for(10.0, np.pi / 6)
    assert '(20, 0.523599)' in str(info.value)


def test_design_for_other_parameters_is_refused_naming_the_difference(design):
    other = dataclasses.replace(design.params, R_a=0.9, k_t=0.075)
    with pytest.raises(ConfigError) as info:
        check_design_params(design, other, where='reference.design')
    message = str(info.value)
    assert info.value.field == 'reference.design'
    assert 'R_a = 0.9 (design: 0.8)' in message and 'k_t = 0.075' in message
    check_design_params(design, design.params)  # its own parameters pass


def test_hand_edited_artifact_is_refused(design, tmp_path):
    save_design(design, tmp_path / 'd')
    path = tmp_path / 'd' / 'design.json'
    document = json.loads(path.read_text())
    document['params']['R_a'] = 0.5
    path.write_text(json.dumps(document))
    with pytest.raises(ConfigError) as info:
        load_design(tmp_path / 'd')
    assert 'hash' in str(info.value)


def test_missing_artifact_says_how_to_make_one(tmp_path):
    with pytest.raises(ConfigError) as info:
        load_design(tmp_path / 'nothing')
    assert 'robust-control design barrier' in str(info.value)


def test_a_missing_design_directory_is_named_itself_not_its_parent(tmp_path):
    """A missing directory used to be reported as "no design artifact at <parent>", with a command that wrote the
    design into the parent."""
    missing = tmp_path / 'designs' / 'mine'
    with pytest.raises(ConfigError) as info:
        load_design(missing)
    assert f'no design directory {missing} ' in str(info.value)
    assert f'--out {missing}`' in str(info.value)
    (tmp_path / 'empty').mkdir()
    with pytest.raises(ConfigError) as info:
        load_design(tmp_path / 'empty' / 'design.json')
    assert f'no design artifact in {tmp_path / "empty"} ' in str(info.value)
