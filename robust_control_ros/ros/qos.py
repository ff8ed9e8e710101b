"""The QoS profiles of the package's topics, in one place, with why each is what it is.

Every profile is reliable and keeps the last ``depth`` samples (volatile durability).  What differs is the depth,
chosen by what an older sample is worth to its reader:

* :data:`PUBLISH_QOS` (100): the outputs a node publishes (``joint_states``, ``plant_state``, ``commands``,
  ``controller_state``, ...).  The writer keeps that many samples for a reader that has not acknowledged them, so
  a recorder or an estimator that falls behind for a moment loses nothing: 100 ms at 1 kHz (with a depth of 10, a
  runner held up for more than 10 ms on a loaded machine lost 51 plant_state samples of a 1 kHz lock-step run).
* :data:`CONTROL_QOS` (1): what a loop answers, a controller's measurement or a plant's command.  Only the newest
  is worth acting on; an older one queued behind it is stale and answering it would be wrong.
* :data:`INPUT_QOS` (1000): the estimator's inputs.  Every sample counts, so a burst (a bag replayed fast) is not
  thinned out.
* :data:`ROWS_QOS` (100): the scenario runner's own readers of plant rows and of the start and ready signals,
  deep enough for a burst while the runner is busy.

The recorder matches what each topic offers instead (``robust_control_ros.ros.bag.subscription_qos``), as
``ros2 bag record`` does.
"""
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ['PUBLISH_QOS', 'CONTROL_QOS', 'INPUT_QOS', 'ROWS_QOS']


def _reliable(depth):
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)


PUBLISH_QOS = _reliable(100)
CONTROL_QOS = _reliable(1)
INPUT_QOS = _reliable(1000)
ROWS_QOS = _reliable(100)
