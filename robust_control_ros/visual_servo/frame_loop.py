"""The three visual-servo nodes' loop in one process, with the same objects and messages' values as over ROS 2:
plant frame → tracker → controller → plant integrates (docs/interfaces.md), and the per-frame cost it measures.
"""
import time

import numpy as np

from robust_control_ros.visual_servo import topics
from robust_control_ros.visual_servo.configure import build_controller, build_plant, build_tracker, ros_run_config

__all__ = ['run_in_process', 'frame_cost']


def run_in_process(scenario, duration=None, timing=None):
    """The lock-step loop the three nodes run over ROS 2, in one process, with the same objects and messages'
    values: plant frame → tracker → controller → plant integrates (docs/interfaces.md).

    Parameters
    ----------
    scenario : robust_control_ros.scenario.Scenario
        A visual-servo scenario as ``load_scenario`` gives it (configured for its case).
    duration : float, optional
        s; default the case's duration.
    timing : list, optional
        Receives the time (s) the tracker and the controller took for each frame (the per-frame cost of part 6).

    Returns
    -------
    (VisualServoLog, dict)
        The log as :func:`robust_control_ros.visual_servo.report.log_from_rows` builds it from recorded topics,
        and the rows per topic (``plant_state``, ``features``, ``controller_state``: lists of label -> value).
    """
    from robust_control_ros.visual_servo.report import log_from_rows
    params = scenario.node_parameters()
    plant = build_plant(params['plant_simulator'])
    tracker = build_tracker(params['feature_tracker'])
    controller = build_controller(params['visual_servo_controller'])
    cfg = ros_run_config(scenario.detail, scenario.ros)
    duration = cfg.duration if duration is None else duration
    n = int(round(duration * cfg.frame_rate))
    period_ns = int(round(1e9 / cfg.frame_rate))
    rows = {'plant_state': [], 'features': [], 'controller_state': []}
    controller.start()      # running from frame 0; over ROS the braked frames before the start are not recorded
    for k in range(n):
        stamp = k * period_ns * 1e-9
        measurement = plant.measurement()
        t0 = time.perf_counter()
        result = tracker.frame(measurement)
        t_ref = round(k * period_ns * 1e-9 / controller.Ts) * controller.Ts
        answer = controller.answer(t_ref, result.phi, result.status)
        if timing is not None:
            timing.append(time.perf_counter() - t0)
        rows['features'].append(dict(zip(topics.FEATURE_LABELS, (stamp, *map(float, result.feature_values())))))
        status = topics.FEATURE_STATUS[result.status]
        rows['controller_state'].append(dict(zip(topics.CONTROLLER_STATE_LABELS, (stamp, *map(
            float, answer.state_values(t_ref, True, result.phi, status))))))
        rows['plant_state'].append(dict(zip(topics.PLANT_STATE_LABELS,
                                            (stamp, *map(float, plant.step(answer.tau, answer.brake))))))
    log = log_from_rows(rows['plant_state'], rows['controller_state'], rows['features'], cfg, duration=duration)[0]
    return log, rows


def frame_cost(scenario='visual_servo_s1', duration=None):
    """Per-frame compute time of tracking + reconstruction + control on a scenario's frames, µs.

    Measured in :func:`run_in_process` around the tracker's and the controller's work per frame (the image is
    rendered before, outside the timing).  ``python -c "from robust_control_ros.visual_servo.frame_loop import
    frame_cost; print(frame_cost())"``.

    Returns
    -------
    dict
        ``frames``, ``mean_us``, ``p50_us``, ``p99_us``, ``max_us``, and the run's ``frames_lost``.
    """
    from robust_control_ros.scenario import load_scenario
    timing = []
    log, _ = run_in_process(load_scenario(scenario), duration=duration, timing=timing)
    us = np.array(timing) * 1e6
    return {'frames': len(us), 'mean_us': round(float(us.mean()), 1), 'p50_us': round(float(np.median(us)), 1),
            'p99_us': round(float(np.percentile(us, 99)), 1), 'max_us': round(float(us.max()), 1),
            'frames_lost': int(np.count_nonzero(log.lost))}
