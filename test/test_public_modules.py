"""Every public module of the package declares ``__all__``, and every name it lists exists.

A public module is one whose dotted name has no part starting with ``_``; the package itself and each
subpackage's ``__init__`` count too. ``__all__`` is what ``from module import *`` gives and what a reader takes
as the module's interface, so a stale entry (a name renamed or moved away) fails here.
"""

import importlib
import importlib.util
import pkgutil

import pytest

import robust_control_ros

#: Packages whose modules may import rclpy (the layering rule): only their modules are skipped, and only when
#: rclpy itself is not installed.
ROS_LAYERS = ('robust_control_ros.ros', 'robust_control_ros.nodes')


def _public_module_names():
    """Dotted names of the package and every module below it without a ``_``-prefixed part."""
    unimportable = []
    names = [robust_control_ros.__name__]
    for info in pkgutil.walk_packages(robust_control_ros.__path__, prefix=robust_control_ros.__name__ + '.',
                                      onerror=unimportable.append):
        names.append(info.name)
    # A subpackage that fails to import is reported by onerror and its modules are not walked: keep its own
    # name so that the test below imports it and shows the error.
    names.extend(unimportable)
    return sorted(name for name in set(names) if not any(part.startswith('_') for part in name.split('.')))


MODULES = _public_module_names()


def _import(name):
    """Import ``name``; skip only a ROS-layer module when rclpy is not installed."""
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        in_ros_layer = any(name == layer or name.startswith(layer + '.') for layer in ROS_LAYERS)
        if in_ros_layer and importlib.util.find_spec('rclpy') is None:
            pytest.skip(f'{name} needs rclpy, which is not installed (missing module {exc.name!r})')
        raise


def test_the_walk_finds_the_subpackages_and_their_modules():
    for name in ('robust_control_ros.systems', 'robust_control_ros.barrier', 'robust_control_ros.barrier.plant',
                 'robust_control_ros.nodes.barrier_controller', 'robust_control_ros.ros.timing'):
        assert name in MODULES


@pytest.mark.parametrize('name', MODULES)
def test_module_declares_all(name):
    module = _import(name)
    assert '__all__' in vars(module), f'{name} (file {module.__file__}) has no __all__'
    listed = module.__all__
    assert isinstance(listed, (list, tuple)), f'{name}.__all__ is a {type(listed).__name__}, not a list or tuple'
    not_strings = [entry for entry in listed if not isinstance(entry, str)]
    assert not not_strings, f'{name}.__all__ has entries that are not strings: {not_strings!r}'
    repeated = sorted({entry for entry in listed if listed.count(entry) > 1})
    assert not repeated, f'{name}.__all__ lists these names more than once: {repeated}'
    missing = [entry for entry in listed if not hasattr(module, entry)]
    assert not missing, f'{name}.__all__ lists names the module does not have: {missing}'
