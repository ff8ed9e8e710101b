"""``robust-control bag``: the ``ros2 bag`` verbs for a pip-only install (MCAP bags, no ROS install needed).

    robust-control bag info BAG                    files, size, duration, start/end, counts, per topic
                                                   type, count, rate and serialization format
    robust-control bag record -a -o DIR            record every topic (or name them: bag record /a /b -o DIR),
                                  [--max-duration S] until Ctrl-C or S seconds; the bag is complete either way
    robust-control bag play BAG [--rate X] [--topics T ...] [--loop] [--start-offset S] [--clock [HZ]]
                                                   republish with the recorded types and offered QoS
    robust-control bag repair BAG [-o DIR | --in-place]
                                                   rebuild a bag left without footer or metadata.yaml (a killed
                                                   recording) from its complete chunks

``info`` and ``repair`` import no rclpy (they read with rosbags, :mod:`robust_control_ros.bags`); ``record``
runs the ``bag_recorder`` node (:mod:`robust_control_ros.nodes.bag_recorder`) and ``play`` the player of
:mod:`robust_control_ros.ros.bag_player`.  A path that is not a readable bag gives one line naming it and the
fault, and exit status 2; a damaged original is never modified.
"""
import argparse
import sys
import time
from datetime import datetime
from pathlib import Path

__all__ = ['EXIT_BAD_BAG', 'INFO_INDENT', 'add_bag_parser', 'main', 'run_info', 'format_info', 'format_size',
           'format_time', 'run_repair', 'run_record', 'run_play']

#: Exit status for a path that is not a (readable) bag, or a bad option.
EXIT_BAD_BAG = 2
#: Indentation of the continuation lines of ``bag info`` (as ``ros2 bag info``).
INFO_INDENT = 19


def add_bag_parser(subparsers):
    """Add ``bag`` and its verbs to the ``robust-control`` subparsers."""
    bag = subparsers.add_parser(
        'bag', help='ros2 bag for pip-only installs: info, record, play, repair (MCAP bags)',
        description='Inspect, record, play and repair rosbag2 bags (MCAP storage), as `ros2 bag` does.')
    verbs = bag.add_subparsers(dest='bag_command', required=True, metavar='{info,record,play,repair}')

    info = verbs.add_parser('info', help='print information about a bag',
                            description='Print information about a bag: files, size, duration, messages, and '
                                        'per topic type, count, rate and serialization format.')
    info.add_argument('bag_path', metavar='bag_path', type=Path, help='bag directory (or its .mcap file)')

    record = verbs.add_parser(
        'record', help='record topics into a bag',
        description='Record ROS 2 topics into a new bag (MCAP storage) until Ctrl-C or --max-duration; '
                    'the bag is complete either way.',
        epilog='Every message is stored as received (serialized CDR) with its receive time, and each topic with '
               "its publishers' offered QoS, so `bag play` (or `ros2 bag play`) can replay it.")
    record.add_argument('topics', nargs='*', metavar='topics', help='topics to record')
    record.add_argument('-a', '--all', action='store_true',
                        help='record every topic that appears (except /rosout, /parameter_events and hidden ones)')
    record.add_argument('-o', '--output', type=Path, default=None,
                        help='bag directory to create (default: rosbag2_YYYY_MM_DD-HH_MM_SS); must not exist')
    record.add_argument('--max-duration', type=float, default=0.0, metavar='S',
                        help='stop after S seconds and complete the bag (default: record until Ctrl-C)')
    record.add_argument('--exclude-topics', nargs='+', default=[], metavar='TOPIC',
                        help='topics never recorded (with -a)')

    play = verbs.add_parser(
        'play', help='play back a bag',
        description='Republish the messages of a bag with their recorded types and offered QoS, timed by their '
                    'receive times (or header stamps) scaled by --rate.')
    play.add_argument('bag_path', metavar='bag_path', type=Path, help='bag directory (or its .mcap file)')
    play.add_argument('-r', '--rate', type=float, default=1.0, help='rate at which to play back messages '
                                                                     '(default 1.0; 2.0 plays twice as fast)')
    play.add_argument('--topics', nargs='+', default=None, metavar='TOPIC', help='play only these topics')
    play.add_argument('-l', '--loop', action='store_true', help='play the bag in a loop until Ctrl-C')
    play.add_argument('--start-offset', type=float, default=0.0, metavar='S',
                      help='start S seconds into the bag (default 0)')
    play.add_argument('--clock', type=float, nargs='?', const=40.0, default=None, metavar='HZ',
                      help='publish /clock from the bag time at HZ (default 40 when given) to act as the ROS time '
                           'source of nodes with use_sim_time')
    play.add_argument('--header-stamps', action='store_true',
                      help='time messages by their header stamp where they have one (default: receive time)')
    play.add_argument('-d', '--delay', type=float, default=0.0, metavar='S',
                      help='sleep S seconds after creating the publishers, before playing')
    play.add_argument('--wait-for-subscribers', type=float, default=0.0, metavar='S',
                      help='wait up to S seconds until every topic has a subscriber before playing (default 0)')
    play.add_argument('--wait-for-all-acked', type=float, default=None, metavar='TIMEOUT_MS',
                      help='at the end, wait up to TIMEOUT_MS until reliable subscribers have acknowledged every '
                           'message (-1: no limit)')

    repair = verbs.add_parser(
        'repair', help='rebuild a bag left without footer or metadata.yaml',
        description='Rebuild a readable bag (MCAP summary and footer, metadata.yaml) from the complete chunks of '
                    'a recording that was killed before it could close, and print the messages recovered per '
                    'topic.  The damaged bag is never modified: the repaired one is written beside it.')
    repair.add_argument('bag_path', metavar='bag_path', type=Path, help='bag directory (or its .mcap file)')
    where = repair.add_mutually_exclusive_group()
    where.add_argument('-o', '--output', type=Path, default=None,
                       help='directory of the repaired bag (default: BAG.repaired beside it); must not exist')
    where.add_argument('--in-place', action='store_true',
                       help='put the repaired bag at BAG and keep the damaged original as BAG.damaged')
    return bag


def main(args):
    """Run ``robust-control bag <verb>`` (argparse namespace); return the exit status."""
    from robust_control_ros.bags import BagError
    verb = args.bag_command
    try:
        if verb == 'info':
            return run_info(args.bag_path)
        if verb == 'repair':
            return run_repair(args.bag_path, args.output, in_place=args.in_place)
        if verb == 'record':
            return run_record(args)
        if verb == 'play':
            return run_play(args)
    except BagError as exc:
        print(f'robust-control bag {verb}: {exc}', file=sys.stderr)
        return EXIT_BAD_BAG
    raise ValueError(f'unknown bag command {verb!r}')


# -- info ----------------------------------------------------------------------------------------

def run_info(path):
    """Print ``bag info`` for ``path``; a damaged bag is a :class:`~robust_control_ros.bags.BagError`."""
    from robust_control_ros.bags import BagError, inspect_bag
    state = inspect_bag(path)
    if not state.healthy:
        count = state.message_count
        what = (f'{count} messages on {len(state.topics)} topics recoverable: run `robust-control bag repair '
                f'{state.path}`') if count else 'no complete message to recover'
        raise BagError(state.path, f'{state.fault}; {what}')
    print(format_info(state))
    return 0


def format_info(state):
    """The text ``ros2 bag info`` prints for a bag, with each topic's rate.

    Parameters
    ----------
    state : robust_control_ros.bags.BagState
        A healthy bag from ``inspect_bag`` (with times).

    Returns
    -------
    str
    """
    pad = ' ' * INFO_INDENT
    start, end = state.start_ns, state.end_ns
    duration = (end - start) if start is not None else 0
    lines = [''] + _field('Files:', [f.name for f in state.files] or [''], pad)
    lines += [f'{"Bag size:":<{INFO_INDENT}}{format_size(state.size_bytes)}',
              f'{"Storage id:":<{INFO_INDENT}}{state.storage_id}',
              f'{"ROS Distro:":<{INFO_INDENT}}{state.ros_distro or "unknown"}',
              f'{"Duration:":<{INFO_INDENT}}{duration / 1e9:.3f}s',
              f'{"Start:":<{INFO_INDENT}}{format_time(start)}',
              f'{"End:":<{INFO_INDENT}}{format_time(end)}',
              f'{"Messages:":<{INFO_INDENT}}{state.message_count}']
    topics = []
    for t in state.topics:
        rate = f'{t.rate_hz:.2f} Hz' if t.rate_hz is not None else '-'
        topics.append(f'Topic: {t.name} | Type: {t.msgtype} | Count: {t.count} | Rate: {rate} | '
                      f'Serialization Format: {t.serialization_format}')
    lines += _field('Topic information:', topics or [''], pad)
    lines += [f'{"Services:":<{INFO_INDENT}}0', 'Service information: ']
    return '\n'.join(lines)


def _field(label, values, pad):
    return [f'{label:<{INFO_INDENT}}{values[0]}'] + [pad + v for v in values[1:]]


def format_size(n):
    """``'41.2 KiB'``: a size in bytes as ``ros2 bag info`` writes it."""
    size, units = float(n), ['B', 'KiB', 'MiB', 'GiB', 'TiB']
    index = 0
    while size >= 1024 and index < len(units) - 1:
        size /= 1024
        index += 1
    return f'{size:.0f} B' if index == 0 else f'{size:.1f} {units[index]}'


def format_time(ns):
    """``'Dec 24 2026 07:45:06.123 (1766562306.123)'``: a time since the epoch, local time."""
    if ns is None:
        return '-'
    sec, rest = divmod(int(ns), 1_000_000_000)
    ms = rest // 1_000_000
    stamp = datetime.fromtimestamp(sec)
    return f'{stamp.strftime("%b %e %Y %H:%M:%S")}.{ms:03d} ({sec}.{ms:03d})'


# -- repair --------------------------------------------------------------------------------------

def run_repair(path, output=None, *, in_place=False):
    """Repair ``path`` (:func:`~robust_control_ros.bags.repair_bag`) and print what was recovered."""
    from robust_control_ros.bags import repair_bag
    result = repair_bag(path, output, in_place=in_place)
    if result.path is None:
        total = sum(result.counts.values())
        print(f'{path}: the bag is complete ({total} messages); nothing to repair')
        return 0
    total = sum(result.counts.values())
    print(f'{path}: {result.fault}')
    print(f'recovered {total} messages on {len(result.counts)} topics into {result.path}')
    width = max((len(t) for t in result.counts), default=0)
    for topic, n in sorted(result.counts.items()):
        print(f'  {topic:<{width}}  {n}')
    for topic in result.skipped:
        print(f'  {topic:<{width}}  not recovered: its message definition cannot be read')
    if result.backup is not None:
        print(f'the damaged original is kept as {result.backup}')
    return 0


# -- record and play (rclpy) ---------------------------------------------------------------------

def run_record(args):
    """``bag record``: the ``bag_recorder`` node with the options as its parameters."""
    if bool(args.all) == bool(args.topics):
        print('robust-control bag record: give the topics to record, or -a for all of them', file=sys.stderr)
        return EXIT_BAD_BAG
    if args.max_duration < 0:
        print(f'robust-control bag record: --max-duration must be >= 0 s, got {args.max_duration:g}',
              file=sys.stderr)
        return EXIT_BAD_BAG
    output = args.output or Path(time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S'))
    if output.exists():
        print(f'robust-control bag record: {output} exists already; a bag is never written into an existing '
              'directory', file=sys.stderr)
        return EXIT_BAD_BAG
    from robust_control_ros.nodes.bag_recorder import record
    return record(output, topics=list(args.topics) or None, exclude=list(args.exclude_topics),
                  max_duration_s=args.max_duration)


def run_play(args):
    """``bag play``: check the bag without ROS, then play it."""
    from robust_control_ros.bags import inspect_bag, BagError
    if not args.rate > 0:
        print(f'robust-control bag play: --rate must be > 0, got {args.rate:g}', file=sys.stderr)
        return EXIT_BAD_BAG
    if args.clock is not None and not args.clock > 0:
        print(f'robust-control bag play: --clock must be > 0 Hz, got {args.clock:g}', file=sys.stderr)
        return EXIT_BAD_BAG
    state = inspect_bag(args.bag_path, times=False)
    if not state.healthy:
        raise BagError(state.path, f'{state.fault}: run `robust-control bag repair {state.path}` and play the '
                                   'repaired bag')
    if args.topics:
        missing = sorted(set(args.topics) - {t.name for t in state.topics})
        if missing:
            raise BagError(state.path, f'has no topic {", ".join(missing)} (it holds '
                                       f'{", ".join(t.name for t in state.topics)})')
    from robust_control_ros.ros.bag_player import PlayOptions, play
    return play(state.path, PlayOptions(
        rate=args.rate, topics=args.topics, loop=args.loop, start_offset_s=args.start_offset,
        clock_hz=args.clock, header_stamps=args.header_stamps, delay_s=args.delay,
        wait_for_subscribers_s=args.wait_for_subscribers, wait_for_all_acked_ms=args.wait_for_all_acked))


if __name__ == '__main__':
    parser = argparse.ArgumentParser(prog='robust-control')
    add_bag_parser(parser.add_subparsers(dest='command', required=True))
    sys.exit(main(parser.parse_args()))
