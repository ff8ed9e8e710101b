"""The Foxglove layouts of config/foxglove/ plot what the nodes really publish.

Every series of a layout names a topic of its system's table in docs/interfaces.md and an entry by index
(``.data[i]`` of a labelled Float64MultiArray, ``.position[i]`` of a JointState); its legend label must be the
label the nodes put at that index (the system's ``topics`` module) and a field the interface table documents.
"""
import json
import re
from pathlib import Path

import pytest

from robust_control_ros.barrier import topics as barrier_topics
from robust_control_ros.pmsm import topics as pmsm_topics
from robust_control_ros.ra_pkm import topics as ra_pkm_topics
from robust_control_ros.visual_servo import topics as visual_servo_topics

ROOT = Path(__file__).resolve().parents[2]
INTERFACES = ROOT / 'docs' / 'interfaces.md'

#: system -> (namespace, heading of its section in docs/interfaces.md, {topic: labels or joint names})
SYSTEMS = {
    'barrier': ('/barrier', '## Boom barrier', {
        'plant_state': barrier_topics.PLANT_STATE_LABELS,
        'controller_state': barrier_topics.CONTROLLER_STATE_LABELS,
        'commands': barrier_topics.COMMAND_LABELS,
        'joint_states': barrier_topics.JOINT_NAMES}),
    'pmsm': ('/pmsm', '## PMSM', {
        'plant_state': pmsm_topics.PLANT_STATE_LABELS,
        'controller_state': pmsm_topics.CONTROLLER_STATE_LABELS,
        'commands': pmsm_topics.COMMAND_LABELS,
        'joint_states': pmsm_topics.JOINT_NAMES}),
    'ra_pkm': ('/ra_pkm', '## RA-PKM', {
        'plant_state': ra_pkm_topics.PLANT_STATE_LABELS,
        'controller_state': ra_pkm_topics.CONTROLLER_STATE_LABELS,
        'commands': ra_pkm_topics.COMMAND_LABELS,
        'joint_states': ra_pkm_topics.JOINT_NAMES}),
    'visual_servo': ('/visual_servo', '## Visual servo', {
        'plant_state': visual_servo_topics.PLANT_STATE_LABELS,
        'controller_state': visual_servo_topics.CONTROLLER_STATE_LABELS,
        'features': visual_servo_topics.FEATURE_LABELS,
        'camera_features': visual_servo_topics.CAMERA_FEATURE_LABELS,
        'commands': visual_servo_topics.COMMAND_LABELS,
        'joint_states': visual_servo_topics.JOINT_NAMES,
        'phi': visual_servo_topics.PHI_NAMES}),
}


_PATH = re.compile(r'^(?P<topic>/[\w/]+)\.(?P<field>data|position)\[(?P<index>\d+)\]$')


def _layout(system):
    return json.loads((ROOT / 'config' / 'foxglove' / f'{system}.json').read_text())


def _interface_rows(heading):
    """{topic: (type cell, content cell)} of the topic tables in the section of docs/interfaces.md under ``heading``."""
    text = INTERFACES.read_text()
    start = text.index(heading)
    end = text.find('\n## ', start + 1)
    rows = {}
    for line in text[start:end if end > 0 else None].splitlines():
        cells = [cell.strip() for cell in re.split(r'(?<!\\)\|', line)[1:-1]]     # \| is a pipe inside a cell
        if len(cells) < 3 or not cells[0].startswith('`'):
            continue
        for topic in re.findall(r'`([^`]+)`', cells[0]):
            rows.setdefault(topic, (cells[1], cells[-1]))
    return rows


def _documented(label, content):
    """True if the interface table's content cell names ``label``: as itself, as ``prefix_*``, as ``q_0..5``, or as
    the vector whose entries it numbers (``e`` for ``e1``)."""
    for token in re.findall(r'`([^`]+)`', content):
        for name in re.split(r'[\s,\[\]=]+', token):
            if name == label or (name.endswith('*') and label.startswith(name[:-1])) \
                    or (name and re.fullmatch(re.escape(name) + r'_?\d+', label)):
                return True
            span = re.fullmatch(r'(\D+?)(\d+)\.\.(\d+)', name)
            if span and label.startswith(span[1]) and label[len(span[1]):].isdigit() \
                    and int(span[2]) <= int(label[len(span[1]):]) <= int(span[3]):
                return True
    return False


def _panels(tree):
    if isinstance(tree, str):
        return [tree]
    return _panels(tree['first']) + _panels(tree['second'])


def _series(system):
    for panel_id, config in _layout(system)['configById'].items():
        for series in config.get('paths', ()):
            yield panel_id, series


@pytest.mark.parametrize('system', sorted(SYSTEMS))
def test_every_panel_of_the_layout_is_placed_once_and_configured(system):
    layout = _layout(system)
    placed = _panels(layout['layout'])
    assert sorted(placed) == sorted(layout['configById'])
    assert len(set(placed)) == len(placed)


@pytest.mark.parametrize('system', sorted(SYSTEMS))
def test_every_plotted_field_is_published_at_that_index_with_that_label(system):
    namespace, heading, labels = SYSTEMS[system]
    rows = _interface_rows(heading)
    plotted = list(_series(system))
    assert plotted, f'{system}.json plots nothing'
    for panel_id, series in plotted:
        match = _PATH.match(series['value'])
        assert match, f'{panel_id}: {series["value"]} is not <topic>.data[i] or <topic>.position[i]'
        topic = match['topic']
        assert topic.startswith(namespace + '/'), f'{panel_id}: {topic} is not under {namespace}'
        name = topic[len(namespace) + 1:]
        assert name in rows, f'{panel_id}: {name} is not a topic of docs/interfaces.md ({heading})'
        index, label = int(match['index']), series['label']
        assert index < len(labels[name]) and labels[name][index] == label, (
            f'{panel_id}: {series["value"]} is {labels[name][index] if index < len(labels[name]) else "beyond"} '
            f'in the node code, the layout says {label}')
        assert _documented(label, rows[name][1]), (
            f'{panel_id}: {label} not documented for {name}')


@pytest.mark.parametrize('system', sorted(SYSTEMS))
def test_the_status_panel_reads_diagnostics(system):
    topics = [config['topicToRender'] for panel_id, config in _layout(system)['configById'].items()
              if panel_id.startswith('DiagnosticSummary!')]
    assert topics == ['/diagnostics']


def test_the_visual_servo_layout_shows_the_camera_image():
    rows = _interface_rows(SYSTEMS['visual_servo'][1])
    images = [config['imageMode']['imageTopic'] for panel_id, config in _layout('visual_servo')['configById'].items()
              if panel_id.startswith('Image!')]
    assert images == ['/visual_servo/image']
    assert 'sensor_msgs/Image' in rows['image'][0]
