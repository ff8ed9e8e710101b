"""Helpers of the CAN tests: bus configurations and a bridge with simulated drives on a virtual channel.

python-can's ``virtual`` interface only (this machine has no vcan).  (This directory has no ``__init__.py``:
as a package ``test/can`` would shadow the ``can`` module of python-can.)"""
import itertools
import os
from contextlib import contextmanager

from robust_control_ros.can.bridge import CanBridge
from robust_control_ros.can.config import bus_config_from_mapping
from robust_control_ros.can.sim_drive import SimulatedDrives

_channels = itertools.count()


def fresh_channel(name=''):
    """A virtual channel nobody else uses (virtual buses of one process share channels by name)."""
    return f'test_{os.getpid()}_{next(_channels)}_{name[:40]}'


#: The barrier board of config/can/barrier_board.yaml as a bus entry, with a 1 s reply timeout (a loaded test
#: machine must not trip a watchdog by accident; the test of the timeout sets its own).
BOARD = {'name': 'motor', 'dbc': 'barrier_board.dbc', 'command_message': 'BARRIER_CMD',
         'feedback_message': 'BARRIER_FB', 'torque_constant': 0.07, 'limits': {'duty': [0, 1]}, 'timeout': 1.0}


def relaxed(config, consumer=1.0, board_timeout=1.0):
    """``config`` (e.g. an example file) with 1 s heartbeat consumer and board timeouts, for tests that are not
    about those watchdogs, and a feedback timeout of 0.5 s: on a loaded machine timing must not decide a test."""
    from dataclasses import replace
    drives = config.with_watchdogs_at_least(consumer).drives
    boards = config.with_watchdogs_at_least(board_timeout).boards
    return replace(config, drives=drives, boards=boards).with_master(feedback_timeout=0.5)


def drive_entry(i, mode='cst', torque=1.0, velocity=50.0, position=('-pi', 'pi'), producer=0.01, consumer=1.0,
                quick_stop_option=2, counts_per_rev=4096, rated_torque=0.086, gear_ratio=1, velocity_unit='counts_per_s'):
    """One drive of a test bus: node id i + 1, named j<i>."""
    return {'name': f'j{i}', 'node_id': i + 1, 'eds': 'sim_drive.eds', 'mode': mode,
            'scaling': {'counts_per_rev': counts_per_rev, 'gear_ratio': gear_ratio, 'rated_torque': rated_torque,
                        'velocity_unit': velocity_unit},
            'limits': {'position': list(position), 'velocity': velocity, 'torque': torque},
            'heartbeat': {'producer': producer, 'consumer': consumer},
            'quick_stop_option': quick_stop_option}


def bus_mapping(channel, drives=(), boards=(), period=0.001, feedback_timeout=0.5, on_fault='stop_all',
                max_missed_cycles=3, enable_timeout=0.05, bitrate=1000000):
    """A test bus: generous feedback timeout (timing never decides a test), short enable timeout."""
    return {'bus': {'interface': 'virtual', 'channel': channel, 'bitrate': bitrate},
            'master': {'period': period, 'feedback_timeout': feedback_timeout, 'max_missed_cycles': max_missed_cycles,
                       'enable_timeout': enable_timeout, 'stop_timeout': 0.5, 'on_fault': on_fault},
            'drives': list(drives), 'boards': list(boards)}


def drives_config(channel, n=3, on_fault='stop_all', master=None, **drive):
    """Bus configuration of n test drives."""
    return bus_config_from_mapping(bus_mapping(channel, [drive_entry(i, **drive) for i in range(n)], on_fault=on_fault,
                                               **(master or {})))


@contextmanager
def drive_rig(config, plant=None, options=None, bus_factory=None, activate=True):
    """Simulated drives and a configured (and activated) bridge on ``config``; everything stopped after."""
    sim = SimulatedDrives(config, plant=plant, options=options)
    bridge = CanBridge(config, bus_factory=bus_factory)
    try:
        bridge.configure()
        if activate:
            bridge.activate()
        yield bridge, sim
    finally:
        try:
            bridge.shutdown()
        finally:
            sim.stop()


def run_until(bridge, done, seconds=2.0, commands=None):
    """Cycle ``bridge`` at its SYNC period (wall clock) until ``done(feedback)`` or ``seconds`` have passed;
    returns the last feedback.  Only for faults detected by a wall-clock watchdog (heartbeat, timeouts)."""
    import time
    period = bridge.config.master.period
    end = time.perf_counter() + seconds
    while True:
        feedback = bridge.cycle(commands)
        if done(feedback) or time.perf_counter() > end:
            return feedback
        time.sleep(period)


def injector(channel):
    """A bare bus on ``channel`` to put frames on it (wrong lengths, error frames)."""
    import can
    return can.Bus(interface='virtual', channel=channel)
