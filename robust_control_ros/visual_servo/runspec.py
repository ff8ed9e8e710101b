"""How a visual-servo scenario runs over ROS 2 (read by the runner, robust_control_ros.ros.bringup).

The plant is put back at q(0), braked, with t = 0; the tracker is seeded with q(0) again; the controller, which
answered every frame with the brakes on while idle, starts with the next φ, and the arm moves from the first frame
with torques, so the recorded run starts at frame 0 of the batch loop (docs/interfaces.md).  The summary adds to the scenario's verdict the frames with a lost feature and their
reasons, the frames with a marker outside the image, the lock-step figures and what each frame cost the tracker
and the controller (their /diagnostics).
"""
import numpy as np

from robust_control_ros.lockstep import reset_start_time
from robust_control_ros.records import lockstep_figures

__all__ = ['START_SERVICES', 'RECORDED_TOPICS', 'period', 'start_time', 'progress_text', 'summarise']

START_SERVICES = ('plant_simulator/reset', 'feature_tracker/reset', 'visual_servo_controller/start')
#: Topics of every measurement mode (``image`` and ``camera_info`` only with the image path: the recorder records
#: them as soon as it discovers their publisher).  ``commands`` flowing before the start (brakes on) also means the
#: controller's torques reach the plant from the first frame.
RECORDED_TOPICS = ('phi', 'features', 'commands', 'controller_state', 'plant_state')


def period(scenario):
    """The camera frame period of the configured case, s."""
    return 1.0 / scenario.detail.case(scenario.case).frame_rate


start_time = reset_start_time


def progress_text(scenario, row):
    return 'arm braked' if row[2] else 'arm moving'


def _node_values(summary, node):
    return next((v for k, v in summary.get('loop_statistics', {}).items() if k.startswith(node)), {})


def _realtime_factor(plant, duration):
    """Plant time over wall time over the run, from the recorder's receive times, or None.

    ``plant`` is the ``plant_state`` :class:`~robust_control_ros.records.SampleTable`: each message's log time
    and the plant time ``t`` (entry 1) of its first sample.  From the first frame with torques to 0.2 s before
    the end: the plant simulator's own ``realtime_factor`` counts from its start, before the nodes were all up,
    and the last frames reach the recorder only while the runner stops the nodes.
    """
    if plant.data.shape[1] < 2:
        return None
    starts = plant.message_starts
    carries = starts < np.append(starts[1:], len(plant))      # messages with a sample
    log_ns, t = plant.message_stamps[carries], plant.data[starts[carries], 1]
    running = (t > 0.0) & (t <= duration - 0.2)
    log_ns, t = log_ns[running], t[running]
    if t.size < 2 or log_ns[-1] <= log_ns[0]:
        return None
    return round(np.float64(t[-1] - t[0]) / (int(log_ns[-1] - log_ns[0]) * 1e-9), 4)   # numpy's rounding


def _first_frame(messages, stamp):
    """The image of the bag whose stamp is ``stamp`` (s), else the first one; None without images.

    ``messages`` may be a stream (:meth:`robust_control_ros.bags.RecordedBag.messages`): it is read up to the
    image found.
    """
    best = None
    for _, msg in messages:
        s = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        if best is None or abs(s - stamp) < 1e-7:
            best = msg
            if abs(s - stamp) < 1e-7:
                break
    if best is None:
        return None
    return np.asarray(best.data, dtype=np.uint8).reshape(best.height, best.width)


def summarise(scenario, out_dir, bag, summary):
    """The scenario's verdict on the recorded run (:func:`robust_control_ros.visual_servo.report.verdict`), plots.

    ``bag`` is the run's :class:`robust_control_ros.bags.RecordedBag`: the record streams are read as arrays, the
    images (image path only) streamed up to the first frame the plots show.
    """
    from robust_control_ros.visual_servo.configure import ros_run_config, sensor_of
    from robust_control_ros.visual_servo.report import jsonable, log_from_rows, measured_pixels, plot_run, verdict

    ns = scenario.namespace
    detail = scenario.detail
    case = scenario.case
    cfg = ros_run_config(detail, scenario.ros, case)
    plant_rows = bag.table(f'{ns}/plant_state')
    controller_rows = bag.table(f'{ns}/controller_state')
    feature_rows = bag.table(f'{ns}/features')
    log, info = log_from_rows(plant_rows, controller_rows, feature_rows, cfg)
    summary['case'] = case
    summary['rate_hz'] = round(cfg.frame_rate, 3)
    summary['measurement'] = {'mode': cfg.mode, 'sensor': sensor_of(cfg), 'delay': cfg.delay,
                              'use_elbow': bool(cfg.use_elbow)}
    summary['frames'] = info
    summary.update(lockstep_figures(summary))
    summary['realtime_factor'] = _realtime_factor(plant_rows, cfg.duration)
    compute = {}
    for node, part in (('feature_tracker', 'frame'), ('visual_servo_controller', 'loop')):
        values = _node_values(summary, node)
        compute[node] = {k: values.get(f'{part}.work_{k}_us') for k in ('mean', 'p99', 'max')}
    summary['compute_us'] = compute
    if log is None:
        summary['error'] = 'no controlled frame was recorded'
        return summary
    summary.update(verdict(log, detail, case))
    summary['frames_lost'] = int(np.count_nonzero(log.lost))
    summary['lost_reasons'] = dict(log.lost_reasons)
    summary['frames_outside'] = int(np.count_nonzero(log.outside))
    first = next((c for c in controller_rows if c.get('active') == 1.0 and c['t_ref'] == 0.0), None)
    background = _first_frame(bag.messages(f'{ns}/image'), first['stamp']) if first else None
    title = f'{scenario.name} ({case}) over ROS 2 at {summary["rate_hz"]:g} Hz, {cfg.mode}/{sensor_of(cfg)}'
    summary['plots'] = [p.name for p in plot_run(log, out_dir, background=background,
                                                 measured_uv=measured_pixels(controller_rows, feature_rows,
                                                                             cfg.duration),
                                                 title=title)]
    return jsonable(summary)
