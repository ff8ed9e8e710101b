"""Random frames at full bus load against the bridge and its simulated devices: a soak test of a hostile bus.

::

    python -m robust_control_ros.can.flood_soak --minutes 10

:class:`RandomFrames` puts random frames on a virtual channel from a thread of its own: any 11-bit identifier
0-0x7FF, a share of 29-bit ones, a few remote frames and error frames, DLC 0-8 with random data, at the frame
rate the bit rate allows (full load) or as many as the machine manages.  Meanwhile the bridge cycles at its
SYNC rate with three simulated CiA 402 drives and the barrier board (:func:`flood_config`), every fault it
reports is counted by kind, and every ``recover_every`` seconds a faulted bridge is asked to :meth:`recover
<robust_control_ros.can.bridge.CanBridge.recover>`.  After the flood the bridge must bring every device back
into operation.  :func:`soak` returns the figures as a :class:`SoakReport`.
"""
import argparse
import logging
import random
import threading
import time
from collections import Counter
from dataclasses import dataclass, field

import can

from robust_control_ros.can.bridge import CanBridge
from robust_control_ros.can.config import bus_config_from_mapping
from robust_control_ros.can.objects import frame_bits
from robust_control_ros.can.sim_board import DcMotor, SimulatedBoard
from robust_control_ros.can.sim_drive import RigidJoints, SimulatedDrives

__all__ = ['MEAN_FRAME_BITS', 'RandomFrames', 'flood_config', 'FloodRig', 'SoakReport', 'soak', 'main']

#: Mean bits of one random frame (DLC uniform in 0-8, without stuff bits).
MEAN_FRAME_BITS = frame_bits(4)


class RandomFrames:
    """A thread that floods a virtual channel with random frames.

    Parameters
    ----------
    channel : str
        python-can ``virtual`` channel.
    bitrate : int
        Bit rate whose full load sets the frame rate, bit/s.
    load : float
        Share of that rate to aim at (1: full load).
    extended, remote, error : float
        Shares of 29-bit data frames, remote frames (11-bit) and error frames.
    seed : int
        Seed of the random frames.

    Attributes
    ----------
    rate : float
        Frames per second aimed at.
    sent : collections.Counter
        Frames sent by kind: ``'standard'``, ``'extended'``, ``'remote'``, ``'error'``.
    failure : BaseException or None
        What stopped the thread, if anything did.
    """

    def __init__(self, channel, bitrate, *, load=1.0, extended=0.02, remote=0.01, error=0.0005, seed=0):
        self.channel = channel
        self.rate = load * bitrate / MEAN_FRAME_BITS
        self.shares = (extended, remote, error)
        self.sent = Counter()
        self.failure = None
        self._random = random.Random(seed)
        self._stop = threading.Event()
        self._thread = None

    @property
    def total(self):
        """Frames sent so far."""
        return sum(self.sent.values())

    @property
    def alive(self):
        """The thread is running."""
        return self._thread is not None and self._thread.is_alive()

    def start(self):
        """Start flooding; returns self."""
        self._thread = threading.Thread(target=self._run, name='random-frames', daemon=True)
        self._thread.start()
        return self

    def stop(self):
        """Stop flooding and wait for the thread."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    def frame(self):
        """One random frame and its kind."""
        r = self._random
        extended, remote, error = self.shares
        u = r.random()
        dlc = r.randint(0, 8)
        if u < error:
            return 'error', can.Message(arbitration_id=r.getrandbits(29), is_error_frame=True,
                                        data=r.randbytes(8))
        if u < error + remote:
            return 'remote', can.Message(arbitration_id=r.randint(0, 0x7FF), is_extended_id=False,
                                         is_remote_frame=True, dlc=dlc)
        if u < error + remote + extended:
            return 'extended', can.Message(arbitration_id=r.getrandbits(29), is_extended_id=True,
                                           data=r.randbytes(dlc))
        return 'standard', can.Message(arbitration_id=r.randint(0, 0x7FF), is_extended_id=False,
                                       data=r.randbytes(dlc))

    def _run(self):
        try:
            with can.Bus(interface='virtual', channel=self.channel) as bus:
                start = time.perf_counter()
                sent = 0
                while not self._stop.is_set():
                    due = int(self.rate * (time.perf_counter() - start)) - sent
                    if due <= 0:
                        time.sleep(0.0005)
                        continue
                    for _ in range(min(due, 200)):      # behind schedule: send, never pile up a backlog
                        kind, msg = self.frame()
                        bus.send(msg)
                        self.sent[kind] += 1
                    sent += min(due, 200)
                    if due > 200:
                        start += (due - 200) / self.rate
        except BaseException as exc:  # reported by the soak, which checks that nothing died
            self.failure = exc


def flood_config(channel, bitrate=1000000, period=0.01):
    """Bus configuration of the soak: three CST drives (nodes 1-3) and the barrier board on ``channel``.

    Watchdogs (heartbeat consumer, board timeout 1 s; feedback timeout 0.2 s) are generous, so that a busy
    machine does not fault the devices by itself; position limits of ±100 rad leave room for the random
    process data the flood feeds the drives.
    """
    drives = [{'name': f'j{i}', 'node_id': i + 1, 'eds': 'sim_drive.eds', 'mode': 'cst',
               'scaling': {'counts_per_rev': 4096, 'gear_ratio': 1, 'rated_torque': 0.086,
                           'velocity_unit': 'counts_per_s'},
               'limits': {'position': [-100.0, 100.0], 'velocity': 50.0, 'torque': 1.0},
               'heartbeat': {'producer': 0.05, 'consumer': 1.0}, 'quick_stop_option': 2} for i in range(3)]
    board = {'name': 'motor', 'dbc': 'barrier_board.dbc', 'command_message': 'BARRIER_CMD',
             'feedback_message': 'BARRIER_FB', 'torque_constant': 0.07, 'limits': {'duty': [0, 1]}, 'timeout': 1.0}
    return bus_config_from_mapping({
        'bus': {'interface': 'virtual', 'channel': channel, 'bitrate': bitrate},
        'master': {'period': period, 'feedback_timeout': 0.2, 'max_missed_cycles': 3, 'enable_timeout': 0.5,
                   'stop_timeout': 0.5, 'on_fault': 'stop_all'},
        'drives': drives, 'boards': [board]})


class FloodRig:
    """The soak's bridge, simulated drives (damped joints) and board on one virtual channel.

    Use it with ``with``: the bridge is configured and activated on entry, everything is stopped on exit.
    """

    def __init__(self, config):
        self.config = config
        self.sim = SimulatedDrives(config, plant=RigidJoints(1e-3, damping=0.05, n=len(config.drives)))
        self.board = SimulatedBoard(config.boards[0], config.bus, config.master.period, plant=DcMotor())
        self.bridge = CanBridge(config)

    def __enter__(self):
        try:
            self.bridge.configure()
            self.bridge.activate()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        """Shut the bridge down, stop the simulated devices."""
        try:
            self.bridge.shutdown()
        finally:
            self.board.stop()
            self.sim.stop()

    def threads_alive(self):
        """Receive threads of the simulated drives and of the board by name: alive (no exception ended them)."""
        notifier = self.board._notifier
        threads = [t for t in getattr(notifier, '_readers', ()) if isinstance(t, threading.Thread)]
        return {'drives': self.sim.receiving(),
                'board': notifier.exception is None and all(t.is_alive() for t in threads)}

    def run(self, seconds, on_cycle=None):
        """Cycle the bridge at its SYNC period for ``seconds`` (wall clock); ``on_cycle(feedback)`` after each."""
        period = self.config.master.period
        start = time.perf_counter()
        k = 0
        feedback = None
        while time.perf_counter() - start < seconds:
            feedback = self.bridge.cycle()
            if on_cycle is not None:
                on_cycle(feedback)
            k += 1
            pause = start + k * period - time.perf_counter()
            if pause > 0:
                time.sleep(pause)
            elif pause < -1.0:
                start, k = time.perf_counter(), 0        # far behind (a loaded machine): do not catch up
        return feedback

    def recover_all(self, seconds=10.0):
        """After the flood: recover until every device is enabled again or ``seconds`` have passed.

        Returns
        -------
        tuple of DeviceStatus
            The last statuses; all enabled without a fault on success.
        """
        end = time.perf_counter() + seconds
        while True:
            self.bridge.recover()
            statuses = self.run(0.3).devices
            if all(s.enabled and s.fault is None for s in statuses) or time.perf_counter() > end:
                return statuses


@dataclass
class SoakReport:
    """Figures of one soak.

    Attributes
    ----------
    seconds : float
        Length of the flood, s.
    frames : dict
        Random frames sent by kind, and ``'rate'`` (achieved frames/s) and ``'aimed_rate'``.
    cycles : int
        Bridge cycles during the flood.
    faults : dict
        Fault kind -> how many times a device reported it (new faults only).
    recoveries : int
        Recover requests during the flood.
    bus : dict
        ``foreign_frames``, ``error_frames`` and the devices' ``bad_frames`` and ``dropped_sdo_responses``.
    recovered : bool
        Every device was enabled again after the flood.
    alive : dict
        The flood thread, the simulated devices' receive threads and the bridge's loop: still running.
    errors : list of str
        Exceptions of the bridge's loop (none expected).
    """

    seconds: float
    frames: dict
    cycles: int
    faults: dict
    recoveries: int
    bus: dict
    recovered: bool
    alive: dict
    errors: list = field(default_factory=list)

    def lines(self):
        """The figures as text lines."""
        sent = sum(v for k, v in self.frames.items() if k not in ('rate', 'aimed_rate'))
        return [f'flood: {self.seconds:.0f} s, {sent} random frames ({self.frames["rate"]:.0f}/s, aimed at '
                f'{self.frames["aimed_rate"]:.0f}/s): ' +
                ', '.join(f'{k} {v}' for k, v in self.frames.items() if k not in ('rate', 'aimed_rate')),
                f'bridge: {self.cycles} cycles, {self.recoveries} recover requests',
                'faults: ' + (', '.join(f'{k} {v}' for k, v in sorted(self.faults.items())) or 'none'),
                'counted: ' + ', '.join(f'{k} {v}' for k, v in self.bus.items()),
                f'recovered after the flood: {self.recovered}',
                'alive: ' + ', '.join(f'{k} {v}' for k, v in self.alive.items()),
                'errors: ' + ('; '.join(self.errors) or 'none')]


def soak(seconds, *, channel='flood_soak', bitrate=1000000, load=1.0, recover_every=1.0, seed=0, progress=None):
    """Flood a bridge with three drives and a board for ``seconds`` and return the :class:`SoakReport`.

    Parameters
    ----------
    seconds : float
        Length of the flood (wall clock).
    channel : str
        Virtual channel (must be unused by anything else in the process).
    bitrate : int
        Of the bus; the flood aims at ``load`` times the frame rate it allows.
    recover_every : float
        A faulted bridge is asked to recover this often, s.
    progress : callable, optional
        ``progress(text)`` about every 30 s.
    """
    config = flood_config(channel, bitrate)
    faults, errors = Counter(), []
    seen = {}
    recoveries = cycles = 0

    def count(feedback):
        nonlocal cycles
        cycles += 1
        for status in feedback.devices:
            if status.fault is not None and seen.get(status.name) is not status.fault:
                faults[status.fault.kind] += 1
            seen[status.name] = status.fault

    with FloodRig(config) as rig:
        flood = RandomFrames(channel, bitrate, load=load, seed=seed).start()
        start = time.perf_counter()
        last_note = start
        bridge_alive = True
        try:
            while time.perf_counter() - start < seconds:
                feedback = rig.run(min(recover_every, seconds), count)
                if any(s.fault is not None for s in feedback.devices):
                    rig.bridge.recover()
                    recoveries += 1
                if progress is not None and time.perf_counter() - last_note > 30.0:
                    last_note = time.perf_counter()
                    progress(f'{last_note - start:.0f} s: {flood.total} frames, {cycles} cycles, '
                             f'{sum(faults.values())} faults, {recoveries} recover requests')
        except Exception as exc:  # the report says what stopped the loop
            errors.append(f'{type(exc).__name__}: {exc}')
            bridge_alive = False
        flood_alive = flood.alive
        flood.stop()
        elapsed = time.perf_counter() - start
        if flood.failure is not None:
            errors.append(f'flood: {type(flood.failure).__name__}: {flood.failure}')
        recovered = False
        if bridge_alive:
            try:
                statuses = rig.recover_all()
                recovered = all(s.enabled and s.fault is None for s in statuses)
            except Exception as exc:  # reported, not raised: the figures still matter
                errors.append(f'recover: {type(exc).__name__}: {exc}')
        bus = rig.bridge.bus_status()
        devices = rig.bridge.status()
        report = SoakReport(
            seconds=elapsed,
            frames={**flood.sent, 'rate': flood.total / elapsed, 'aimed_rate': flood.rate},
            cycles=cycles, faults=dict(faults), recoveries=recoveries,
            bus={'foreign_frames': bus.foreign_frames, 'error_frames': bus.error_frames,
                 'bad_frames': sum(s.bad_frames for s in devices),
                 'dropped_sdo_responses': sum(s.dropped_sdo_responses for s in devices)},
            recovered=recovered,
            alive={'flood': flood_alive, 'bridge': bridge_alive, **rig.threads_alive()},
            errors=errors)
    return report


def main(argv=None):
    """Command line: ``--minutes``, ``--bitrate``, ``--load``, ``--seed``; exit status 1 if anything died or
    the devices did not recover."""
    parser = argparse.ArgumentParser(prog='python -m robust_control_ros.can.flood_soak', description=__doc__.split('\n')[0])
    parser.add_argument('--minutes', type=float, default=10.0)
    parser.add_argument('--bitrate', type=int, default=1000000)
    parser.add_argument('--load', type=float, default=1.0, help='share of the full-load frame rate')
    parser.add_argument('--recover-every', type=float, default=1.0, help='s between recover requests')
    parser.add_argument('--seed', type=int, default=0)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.CRITICAL)   # canopen logs every malformed frame it is fed
    report = soak(args.minutes * 60.0, bitrate=args.bitrate, load=args.load, recover_every=args.recover_every,
                  seed=args.seed, progress=print)
    for line in report.lines():
        print(line)
    ok = report.recovered and all(report.alive.values()) and not report.errors
    return 0 if ok else 1


if __name__ == '__main__':
    raise SystemExit(main())
