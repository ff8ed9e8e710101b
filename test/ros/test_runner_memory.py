"""The runner keeps a bounded view of the plant's rows, whatever the length of the run."""
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from robust_control_ros.records import SAMPLES_LABEL
from robust_control_ros.ros.bringup import _PlantRows


def _message(first, n=8):
    """A batch of ``n`` plant rows (stamp, t, x) as a composed loop publishes them."""
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=SAMPLES_LABEL, size=n, stride=3 * n),
                      MultiArrayDimension(label='stamp,t,x', size=3, stride=3)]
    msg.data = [v for k in range(first, first + n) for v in (1e-3 * k, 1e-3 * k, 0.5)]
    return msg


def test_an_hour_of_rows_is_counted_not_held():
    rows = _PlantRows()
    rows.on_message(_message(0))
    rows.mark()
    for first in range(8, 8 + 8 * 50, 8):
        rows.on_message(_message(first))
    assert len(rows.since_mark()) == 400 and rows.since_mark()[0][0] == 0.008
    rows.release()
    for first in range(408, 408 + 8 * 20_000, 8):     # 160 000 more rows after the start was found
        rows.on_message(_message(first))
    assert rows.count == 8 + 400 + 160_000
    assert rows.last == [1e-3 * 160_407, 1e-3 * 160_407, 0.5]
    assert rows.since_mark() == []
    assert not [name for name, value in vars(rows).items() if isinstance(value, list) and len(value) > 3]


def test_a_message_without_rows_changes_nothing():
    rows = _PlantRows()
    rows.on_message(Float64MultiArray())
    assert rows.count == 0 and rows.last is None
