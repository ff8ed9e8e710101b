"""The registry of systems: every dotted name in it resolves, and the places that used to keep their own
lists of systems read it."""
import importlib
import re
from pathlib import Path

import pytest

from robust_control_ros import systems
from robust_control_ros.resources import config_path

PACKAGE = Path(systems.__file__).resolve().parent


@pytest.mark.parametrize('record', systems.SYSTEMS, ids=lambda s: s.name)
def test_every_name_in_a_record_resolves(record):
    targets = [record.loader, record.can_model, record.summary_table, *record.plant_models.values()]
    for target in filter(None, targets):
        assert callable(systems.resolve(target)), target
    for node, scenario in record.node_defaults.items():
        assert (config_path('scenarios') / f'{scenario}.yaml').is_file(), (node, scenario)
    assert bool(record.batch_call) == (not record.ros)


@pytest.mark.parametrize('record', [s for s in systems.SYSTEMS if s.ros], ids=lambda s: s.name)
def test_every_ros_system_keeps_the_contracts(record):
    runspec = importlib.import_module(f'robust_control_ros.{record.name}.runspec')
    assert isinstance(runspec, systems.Runspec)
    configure = importlib.import_module(f'robust_control_ros.{record.name}.configure')
    assert isinstance(configure, systems.Configure)


@pytest.mark.parametrize('record', [s for s in systems.SYSTEMS if s.ros], ids=lambda s: s.name)
def test_a_run_writes_no_file_its_record_does_not_list(record):
    """The files a system's report and runspec write are in its record, so that the next run into the same
    ``--out`` may replace them (the runner removes only what its manifest lists)."""
    folder = PACKAGE / record.name
    written = set()
    for module in ('report.py', 'runspec.py'):
        path = folder / module
        if path.is_file():
            written |= set(re.findall(r"'([a-z_]+\.(?:png|npz))'", path.read_text()))
    listed = set(record.outputs)
    for other in systems.SYSTEMS:       # plots named alike in two systems are listed once, by the first
        listed |= set(other.outputs) & written
    assert written <= listed, sorted(written - listed)
    assert set(record.outputs) <= set(systems.run_outputs())


def test_the_old_registries_are_the_registry():
    from robust_control_ros import scenario
    from robust_control_ros.ros import bringup, scenario_params
    from robust_control_ros.ros.plants import can_common
    assert scenario.SYSTEMS == systems.ros_systems()
    assert scenario.COMPOSED_SYSTEMS == systems.composed_systems()
    assert scenario.BATCH_ONLY == systems.batch_only_systems()
    assert scenario_params.NODE_DEFAULT_SCENARIOS == systems.node_default_scenarios()
    assert bringup.RUN_OUTPUTS == systems.run_outputs()
    assert set(systems.can_models()) == {'barrier', 'ra_pkm'}
    from robust_control_ros.nodes import plant_simulator
    assert plant_simulator.MODELS == systems.plant_models()
    assert can_common.can_model.__module__ == 'robust_control_ros.ros.plants.can_common'


def test_an_unknown_system_is_named():
    with pytest.raises(KeyError, match="no system 'crane'.*barrier"):
        systems.system('crane')
