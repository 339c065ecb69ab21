"""ros2 bag record|info|play|reindex: rosbag2 folders through rosbags, as rosbag2's CLI does.

- ``record`` runs the project's recorder node (swarm_analysis.recorder) in this process: MCAP
  (default) or sqlite3, metadata.yaml version 9, the publishers' offered QoS recorded.
- ``info`` prints what rosbag2 prints, from metadata.yaml.
- ``play`` re-publishes the recorded bytes with the recorded timing (scaled by ``--rate``) and
  the recorded QoS (rosbag2's rule: the offers if they agree, else reliable + volatile).
- ``reindex`` rebuilds metadata.yaml from the storage file and repairs an MCAP file that was cut
  short (a killed recording); see docs/bags.md.

Stand-in extensions (not in rosbag2): ``record --flush-period S``.
The bag code is swarm_analysis.core.bagio; it and rclpy are imported only when a verb runs, so
``ros2 run`` works without them.
"""

from __future__ import annotations

from datetime import datetime
from pathlib import Path
import sys
import time

INDENT = 19  # rosbag2 info: width of the longest field name ("Topic information: ")


def add_parser(sub) -> None:
    p = sub.add_parser('bag', help='Various rosbag related sub-commands',
                       description='Various rosbag related sub-commands')
    verbs = p.add_subparsers(dest='bag_verb', metavar='Commands')

    rec = verbs.add_parser('record', help='Record ROS data to a bag',
                           description='Record ROS data to a bag')
    rec.add_argument('topics', nargs='*', default=[], help='List of topics to record.')
    rec.add_argument('-a', '--all', '--all-topics', dest='all', action='store_true',
                     help='Record all topics (except those excluded).')
    rec.add_argument('-e', '--regex', default='',
                     help='Record only topics matching this regular expression.')
    rec.add_argument('-x', '--exclude-regex', '--exclude', dest='exclude_regex', default='',
                     help='Exclude topics matching this regular expression (applies to -a).')
    rec.add_argument('--exclude-topics', nargs='+', default=[], metavar='TOPIC',
                     help='Topics not to record (applies to -a).')
    rec.add_argument('--include-hidden-topics', action='store_true',
                     help='Also record hidden topics with -a.')
    rec.add_argument('-o', '--output', default='',
                     help='Destination of the bag folder (default: rosbag2_<date>).')
    rec.add_argument('-s', '--storage', default='mcap', choices=['mcap', 'sqlite3'],
                     help="Storage identifier (default: 'mcap').")
    rec.add_argument('--use-sim-time', action='store_true',
                     help='Stamp messages with the time of /clock.')
    rec.add_argument('-p', '--polling-interval', type=int, default=100, metavar='MS',
                     help='Period of polling the graph for new topics, ms (default: 100).')
    rec.add_argument('--flush-period', type=float, default=1.0, metavar='S',
                     help='[stand-in] Make the data durable every S seconds: a killed '
                          'recording loses at most that much (default: 1.0).')
    rec.add_argument('--node-name', default='rosbag2_recorder',
                     help='Name of the recorder node (default: rosbag2_recorder).')
    rec.set_defaults(func=record)

    info_p = verbs.add_parser('info', help='Print information about a bag to the screen',
                              description='Print information about a bag to the screen')
    info_p.add_argument('bag_path', help='Bag to open')
    info_p.set_defaults(func=info)

    play_p = verbs.add_parser('play', help='Play back ROS data from a bag',
                              description='Play back ROS data from a bag')
    play_p.add_argument('bag_path', help='Bag to open')
    play_p.add_argument('-r', '--rate', type=float, default=1.0,
                        help='Rate at which to play back messages (default: 1.0).')
    play_p.add_argument('--topics', nargs='+', default=[], metavar='TOPIC',
                        help='Topics to replay (default: all).')
    play_p.add_argument('--clock', type=float, nargs='?', const=40.0, default=0.0,
                        metavar='HZ', help='Publish /clock at this frequency, Hz (default '
                                           'when given without a value: 40).')
    play_p.add_argument('-l', '--loop', action='store_true', help='Play the bag in a loop.')
    play_p.add_argument('-d', '--delay', type=float, default=0.0, metavar='S',
                        help='Sleep S seconds after creating the publishers, before playing.')
    play_p.add_argument('--wait-for-subscribers', type=float, default=0.0, metavar='TIMEOUT',
                        help='[stand-in] Before playing, wait up to TIMEOUT s until every topic '
                             'played has a subscriber, then 0.5 s for the subscribers to match '
                             'back (best-effort samples sent before that are lost).')
    play_p.set_defaults(func=play)

    re_p = verbs.add_parser('reindex', help='Reconstruct metadata.yaml of a bag (and repair a '
                                            'storage file that was cut short)',
                            description='Reconstruct metadata.yaml of a bag')
    re_p.add_argument('bag_path', help='Bag folder to reindex')
    re_p.add_argument('storage_id', nargs='?', choices=['mcap', 'sqlite3'],
                      help='Storage of the bag (default: detected from the file name).')
    re_p.add_argument('--no-backup', action='store_true',
                      help='Do not keep the original of a repaired MCAP file as <name>.orig.')
    re_p.set_defaults(func=reindex)
    p.set_defaults(func=lambda args: (p.print_help(), 0)[1])


# ---------------------------------------------------------------------------------------------
# info: rosbag2's format_bag_meta_data
# ---------------------------------------------------------------------------------------------

def format_seconds(ns: int) -> str:
    """A time or duration in ns as 'S.NNNNNNNNN' (rosbag2 prints nanoseconds)."""
    sec, frac = divmod(int(ns), 10**9)
    return f'{sec}.{frac:09d}'


def format_time_point(ns: int) -> str:
    """'Mon dd YYYY HH:MM:SS.NNNNNNNNN (S.NNNNNNNNN)' in local time, as rosbag2 prints it."""
    sec, frac = divmod(int(ns), 10**9)
    return (f"{time.strftime('%b %e %Y %H:%M:%S', time.localtime(sec))}.{frac:09d} "
            f'({format_seconds(ns)})')


def format_file_size(size: int) -> str:
    """rosbag2's size: B without decimals, then KiB, MiB, GiB, TiB with one."""
    value = float(size)
    units = ['B', 'KiB', 'MiB', 'GiB', 'TiB']
    index = 0
    while value >= 1024 and index < 4:
        value /= 1024
        index += 1
    return f'{value:.{0 if index == 0 else 1}f} {units[index]}'


def format_info(summary) -> str:
    """The text `ros2 bag info` prints for a bagio.BagSummary (without the final newline)."""
    pad = ' ' * INDENT
    out = ['']
    files = list(summary.files) or ['']
    out.append('Files:             ' + files[0])
    out += [pad + f for f in files[1:]]
    out.append('Bag size:          ' + format_file_size(summary.size_bytes))
    out.append('Storage id:        ' + summary.storage_id)
    out.append('ROS Distro:        ' + (summary.ros_distro or 'unknown'))
    out.append('Duration:          ' + format_seconds(summary.duration_ns) + 's')
    out.append('Start:             ' + format_time_point(summary.start_ns))
    out.append('End:               ' + format_time_point(summary.end_ns))
    out.append(f'Messages:          {summary.message_count}')
    topics = sorted(summary.topics, key=lambda t: t.name)
    lines = [f'Topic: {t.name} | Type: {t.msgtype} | Count: {t.count} | '
             f'Serialization Format: {t.serialization_format}' for t in topics] or ['']
    out.append('Topic information: ' + lines[0])
    out += [pad + line for line in lines[1:]]
    out.append('Service:           0')
    out.append('Service information: ')
    out += format_recorder_stats(summary.recorder_stats)
    return '\n'.join(out)


def format_recorder_stats(stats: dict) -> list[str]:
    """The recorder's own counts (metadata.yaml custom_data), after rosbag2's fields.

    Per topic: messages received, messages the publishers sent that never arrived (the
    middleware's message-lost count), and the publishers seen.
    """
    topics = (stats or {}).get('topics') or {}
    if not topics:
        return []
    pad = ' ' * INDENT
    lines = [f'Topic: {name} | Received: {s.get("received", 0)} | Lost: {s.get("lost", 0)} | '
             f'Publishers: {s.get("publishers", 0)}' for name, s in sorted(topics.items())]
    lost = sum(int(s.get('lost', 0)) for s in topics.values())
    out = ['Recorder counts:   ' + lines[0]] + [pad + line for line in lines[1:]]
    out.append(f'Recorder lost:     {lost}' + (f' ({stats["lost"]})' if stats.get('lost') else ''))
    return out


def info(args) -> int:
    from swarm_analysis.core import bagio

    try:
        summary = bagio.bag_summary(args.bag_path)
    except (FileNotFoundError, bagio.BagError) as exc:
        print(f'ros2 bag info: {exc}', file=sys.stderr)
        return 1
    print(format_info(summary))
    return 0


# ---------------------------------------------------------------------------------------------
# record
# ---------------------------------------------------------------------------------------------

def record(args) -> int:
    if not (args.all or args.topics or args.regex):
        print('ros2 bag record: Invalid choice: Must specify topic(s), --all or --regex',
              file=sys.stderr)
        return 2
    try:
        from rclpy.parameter import Parameter

        from swarm_analysis import recorder
        from swarm_analysis.core import bagio
    except ImportError as exc:
        print(f'ros2 bag record needs rclpy and swarm_analysis ({exc}): source scripts/env.sh',
              file=sys.stderr)
        return 1
    output = args.output or bagio.default_bag_name(datetime.now())
    if Path(output).exists():
        print(f"ros2 bag record: Output folder '{output}' already exists.", file=sys.stderr)
        return 1
    if args.polling_interval <= 0:
        print('ros2 bag record: --polling-interval must be > 0 ms', file=sys.stderr)
        return 2
    overrides = [
        Parameter('output', value=output),
        Parameter('storage', value=args.storage),
        Parameter('all', value=bool(args.all)),
        Parameter('regex', value=args.regex),
        Parameter('exclude_regex', value=args.exclude_regex),
        Parameter('include_hidden', value=bool(args.include_hidden_topics)),
        Parameter('discovery_period_s', value=args.polling_interval / 1000.0),
        Parameter('flush_period_s', value=float(args.flush_period)),
        Parameter('use_sim_time', value=bool(args.use_sim_time)),
    ]
    if args.topics:
        overrides.append(Parameter('topics', Parameter.Type.STRING_ARRAY, list(args.topics)))
    if args.exclude_topics:
        overrides.append(Parameter('exclude_topics', Parameter.Type.STRING_ARRAY,
                                   list(args.exclude_topics)))
    return recorder.main(args=[sys.argv[0]], parameter_overrides=overrides,
                         node_name=args.node_name)


# ---------------------------------------------------------------------------------------------
# play
# ---------------------------------------------------------------------------------------------

def wall_offsets(timestamps_ns, start_ns: int, rate: float) -> list[float]:
    """When (s after the start of playback) each message is due: bag time / rate."""
    return [(t - start_ns) / 1e9 / rate for t in timestamps_ns]


class _Stop(Exception):
    pass


def play(args) -> int:
    from swarm_analysis.core import bagio

    if args.rate <= 0:
        print(f'ros2 bag play: --rate={args.rate} is out of range: must be > 0', file=sys.stderr)
        return 2
    if args.clock < 0 or args.delay < 0:
        print('ros2 bag play: --clock and --delay must be >= 0', file=sys.stderr)
        return 2
    try:
        summary = bagio.bag_summary(args.bag_path)
    except (FileNotFoundError, bagio.BagError) as exc:
        print(f'ros2 bag play: {exc}', file=sys.stderr)
        return 1
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from swarm_analysis import recorder

    rclpy.init(args=[sys.argv[0]])
    node = None
    try:
        node = Node('rosbag2_player', enable_rosout=False, start_parameter_services=False)
        log = node.get_logger()
        pubs = {}
        for topic in summary.topics:
            if args.topics and topic.name not in args.topics:
                continue
            try:
                cls = recorder.message_class(topic.msgtype)
            except (ImportError, AttributeError, ValueError) as exc:
                log.warning(f'not playing {topic.name}: no Python type {topic.msgtype} ({exc})')
                continue
            request = bagio.playback_qos(topic.offered_qos, topic.name)
            for warning in request.warnings:
                log.warning(warning)
            pubs[topic.name] = node.create_publisher(
                cls, topic.name, recorder.profile_from_request(request, recorder.PLAYBACK_DEPTH))
        clock_pub = None
        if args.clock > 0:
            from rosgraph_msgs.msg import Clock
            clock_pub = node.create_publisher(
                Clock, '/clock', QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        if args.wait_for_subscribers > 0:
            _wait_for_subscribers(pubs, args.wait_for_subscribers, rclpy, log)
        _wait(args.delay, rclpy)
        while True:
            _play_once(args, summary, pubs, clock_pub, rclpy)
            if not args.loop:
                break
        _wait(0.3, rclpy)  # let the last best-effort samples leave the writers
    except (KeyboardInterrupt, ExternalShutdownException, _Stop):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _wait(seconds: float, rclpy) -> None:
    end = time.monotonic() + seconds
    while (left := end - time.monotonic()) > 0:
        if not rclpy.ok():
            raise _Stop
        time.sleep(min(left, 0.05))


def _wait_for_subscribers(pubs, timeout: float, rclpy, log) -> None:
    end = time.monotonic() + timeout
    while any(p.get_subscription_count() == 0 for p in pubs.values()):
        if time.monotonic() > end:
            missing = [t for t, p in pubs.items() if p.get_subscription_count() == 0]
            log.warning(f'no subscriber after {timeout} s on {missing}: playing anyway')
            return
        _wait(0.02, rclpy)
    _wait(0.5, rclpy)  # discovery is not symmetric: let the readers match the writers too


def _play_once(args, summary, pubs, clock_pub, rclpy) -> None:
    from swarm_analysis.core import bagio

    start_wall = time.monotonic()
    start_ns = summary.start_ns
    period = 1.0 / args.clock if clock_pub is not None else None
    next_clock = start_wall

    def tick(now: float) -> None:
        nonlocal next_clock
        if clock_pub is None or now < next_clock:
            return
        from rosgraph_msgs.msg import Clock
        msg = Clock()
        bag_ns = start_ns + int((now - start_wall) * args.rate * 1e9)
        msg.clock.sec, msg.clock.nanosec = divmod(bag_ns, 10**9)
        clock_pub.publish(msg)
        next_clock = max(next_clock + period, now)

    if not pubs:
        return
    for rec in bagio.read_raw(args.bag_path, topics=list(pubs)):
        due = start_wall + wall_offsets([rec.timestamp_ns], start_ns, args.rate)[0]
        while True:
            now = time.monotonic()
            tick(now)
            if now >= due:
                break
            if not rclpy.ok():
                raise _Stop
            wake = min(due, next_clock) if clock_pub is not None else due
            time.sleep(min(max(wake - now, 0.0), 0.05))
        pubs[rec.topic].publish(rec.data)


# ---------------------------------------------------------------------------------------------
# reindex
# ---------------------------------------------------------------------------------------------

def reindex(args) -> int:
    from swarm_analysis.core import bagio

    try:
        storage_id, _files = bagio.storage_files(Path(args.bag_path))
        if args.storage_id and args.storage_id != storage_id:
            print(f'ros2 bag reindex: {args.bag_path} holds {storage_id} storage, not '
                  f'{args.storage_id}', file=sys.stderr)
            return 1
        report = bagio.reindex(args.bag_path, keep_original=not args.no_backup)
    except (FileNotFoundError, bagio.BagError) as exc:
        print(f'ros2 bag reindex: {exc}', file=sys.stderr)
        return 1
    print(report.describe())
    return 0
