"""The simulated CAN devices in a process of their own (sim_drives) on a udp_multicast bus between processes:
``robust-control run`` of RA-PKM S1 through them passes its verdict, and a third bus member in this process, which
only listens, sees the traffic a drives engineer would check with candump (SYNC, the drives' TPDOs, heartbeats,
and the bridge's TIME frame)."""
import json
import os
import random
import subprocess
import sys
import threading
from collections import Counter

import pytest
import yaml

from robust_control_ros.can.bus import open_bus
from robust_control_ros.can.config import BusSettings

#: This file's DDS domain (no other test uses it).
DOMAIN_ID = '85'
NODE_IDS = (1, 2, 3)


class _Listener:
    """Counts the frames of a udp_multicast group by CAN id, in a thread, until :meth:`stop`."""

    def __init__(self, group):
        self.bus = open_bus(BusSettings('udp_multicast', group, 1000000))
        self.counts = Counter()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.is_set():
            msg = self.bus.recv(0.2)
            if msg is not None:
                self.counts[msg.arbitration_id] += 1

    def stop(self):
        self._stop.set()
        self._thread.join(5.0)
        self.bus.shutdown()
        return self.counts


@pytest.mark.slow
def test_ra_pkm_s1_passes_with_the_drives_in_their_own_process_and_a_listener_sees_the_bus(tmp_path):
    rng = random.SystemRandom()
    group = f'239.{rng.randint(1, 254)}.{rng.randint(1, 254)}.{rng.randint(1, 254)}'   # this run's bus only
    scenario = tmp_path / 'ra_pkm_s1_can_udp.yaml'
    scenario.write_text(yaml.safe_dump({'extends': 'ra_pkm_s1_can_udp', 'can': {'bus': {'channel': group}}}))
    out = tmp_path / 'run'
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=DOMAIN_ID, PYTHONUNBUFFERED='1')
    listener = _Listener(group)
    try:
        run = subprocess.run([sys.executable, '-m', 'robust_control_ros.cli', 'run', str(scenario), '--out', str(out),
                              '--quiet'], env=env, capture_output=True, text=True, timeout=600)
    finally:
        counts = listener.stop()
    summary = json.loads((out / 'summary.json').read_text())
    assert run.returncode == 0, (run.returncode, run.stderr[-3000:], summary.get('verdict_reason'))
    assert 'error' not in summary, summary.get('error')
    assert summary['node_exit_status'] == {'sim_drives': 0, 'can_bridge': 0, 'ra_pkm_controller': 0}
    assert summary['passed'], [c for c in summary['criteria'] if not c['passed']]
    assert summary['samples']['samples'] == 2000 and summary['samples']['safe_output_samples'] == 0
    bus = summary['loop_statistics']['can_bridge: bus']
    assert bus['foreign_frames'] == 0 and bus['error_frames'] == 0 and bus['bus_state'] == 'ok'
    # the listener saw the whole experiment's SYNCs and every drive's TPDOs and heartbeats, and the TIME frame
    assert counts[0x080] >= summary['samples']['samples']
    assert counts[0x100] >= 1
    for node in NODE_IDS:
        assert counts[0x180 + node] >= summary['samples']['samples'], (node, counts)    # TPDO1
        assert counts[0x280 + node] >= summary['samples']['samples'], (node, counts)    # TPDO2
        assert counts[0x200 + node] > 0, (node, counts)                                  # RPDO1 of the bridge
        assert counts[0x700 + node] > 0, (node, counts)                                  # heartbeat
