"""ros2 topic list|echo|hz: graph queries and subscriptions, printed as ros2topic prints them.

- ``list [-t]``: the topics of the graph, sorted, ``/name [type]`` with ``-t``.
- ``echo TOPIC [TYPE]``: each message as YAML (fields in definition order, arrays and strings
  longer than ``--truncate-length`` cut with '...'), then ``---``; ``--field a.b`` prints one
  field; ``--once`` / ``-n N`` stop after one / N messages ([stand-in] ``-n``). The QoS adapts to
  the publishers (best-effort if any is, transient-local if all are), as ros2topic does.
- ``hz TOPIC``: every second of messages, ``average rate``, ``min``/``max``/``std dev`` of the
  periods and the ``window`` (number of periods), from the node clock (``--wall-time``: wall).

No daemon: each call makes its own (hidden) node and waits ``--spin-time`` for discovery.
rclpy is imported only when a verb runs.
"""

from __future__ import annotations

import array
import math
import os
import sys
import time

import yaml

DEFAULT_TRUNCATE_LENGTH = 128
DEFAULT_WINDOW_SIZE = 10000
DEFAULT_SPIN_TIME = 0.5


def _nonnegative_int(text: str) -> int:
    import argparse
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError('value must be non-negative integer')
    return value


def add_parser(sub) -> None:
    p = sub.add_parser('topic', help='Various topic related sub-commands',
                       description='Various topic related sub-commands')
    verbs = p.add_subparsers(dest='topic_verb', metavar='Commands')

    ls = verbs.add_parser('list', help='Output a list of available topics',
                          description='Output a list of available topics')
    ls.add_argument('-t', '--show-types', action='store_true',
                    help='Additionally show the topic type')
    ls.add_argument('--include-hidden-topics', action='store_true',
                    help='Consider hidden topics as well')
    ls.add_argument('--spin-time', type=float, default=DEFAULT_SPIN_TIME,
                    help=f'Spin time in seconds to wait for discovery '
                         f'(default: {DEFAULT_SPIN_TIME})')
    ls.set_defaults(func=list_topics)

    echo_p = verbs.add_parser('echo', help='Output messages from a topic',
                              description='Output messages from a topic')
    echo_p.add_argument('topic_name', help="Name of the ROS topic to listen to (e.g. '/chatter')")
    echo_p.add_argument('message_type', nargs='?',
                        help="Type of the ROS message (e.g. 'std_msgs/msg/String')")
    echo_p.add_argument('--once', action='store_true',
                        help='Print the first message received and then exit')
    echo_p.add_argument('-n', '--times', type=_nonnegative_int, default=0, metavar='N',
                        help='[stand-in] Print N messages and then exit (0: no limit)')
    echo_p.add_argument('--field', default=None,
                        help='Echo a selected field of a message, e.g. stamp.sec')
    echo_p.add_argument('--full-length', '-f', action='store_true',
                        help='Output all elements for arrays and strings')
    echo_p.add_argument('--truncate-length', '-l', type=_nonnegative_int,
                        default=DEFAULT_TRUNCATE_LENGTH,
                        help='The length to truncate arrays and strings to '
                             f'(default: {DEFAULT_TRUNCATE_LENGTH})')
    echo_p.add_argument('--no-arr', action='store_true', help="Don't print array fields")
    echo_p.add_argument('--no-str', action='store_true', help="Don't print string fields")
    echo_p.add_argument('--flow-style', action='store_true',
                        help='Print collections in the block style (not available with csv '
                             'format)')
    echo_p.add_argument('--qos-reliability', choices=['reliable', 'best_effort'],
                        help='Quality of service reliability setting (default: adapted to the '
                             'publishers)')
    echo_p.add_argument('--qos-durability', choices=['volatile', 'transient_local'],
                        help='Quality of service durability setting (default: adapted to the '
                             'publishers)')
    echo_p.add_argument('--qos-depth', type=_nonnegative_int, default=10,
                        help='Queue size setting (default: 10)')
    echo_p.add_argument('--spin-time', type=float, default=DEFAULT_SPIN_TIME,
                        help='Time to wait for publishers before choosing the QoS, s')
    echo_p.set_defaults(func=echo)

    hz_p = verbs.add_parser('hz', help='Print the average publishing rate to screen',
                            description='Print the average publishing rate to screen')
    hz_p.add_argument('topic_name', help="Name of the ROS topic to listen to (e.g. '/chatter')")
    hz_p.add_argument('--window', '-w', dest='window_size', type=_nonnegative_int,
                      default=DEFAULT_WINDOW_SIZE, metavar='WINDOW',
                      help='window size, in # of messages, for calculating rate '
                           f'(default: {DEFAULT_WINDOW_SIZE}; 0: no limit)')
    hz_p.add_argument('--wall-time', dest='use_wtime', action='store_true',
                      help='calculates rate using wall time which can be helpful when clock '
                           'is not published during simulation')
    hz_p.set_defaults(func=hz)
    p.set_defaults(func=lambda args: (p.print_help(), 0)[1])


# ---------------------------------------------------------------------------------------------
# pure helpers (no rclpy): message -> YAML, rate statistics
# ---------------------------------------------------------------------------------------------

def is_message(value) -> bool:
    """Whether ``value`` is a generated ROS message (it lists its fields)."""
    return hasattr(type(value), 'get_fields_and_field_types')


def _element_type(field_type: str) -> str:
    # 'sequence<float, 5>' / 'sequence<float>' / 'float[3]' -> 'float'
    if field_type.startswith('sequence<'):
        return field_type[len('sequence<'):].split(',')[0].rstrip('>')
    return field_type.split('[')[0]


def to_plain(value, *, truncate_length: int | None = DEFAULT_TRUNCATE_LENGTH,
             no_arr: bool = False, no_str: bool = False, field_type: str = ''):
    """A message (or a field value) as plain Python (dicts in field order, lists, scalars)."""
    if is_message(value):
        out = {}
        for name, ftype in value.get_fields_and_field_types().items():
            out[name] = to_plain(getattr(value, name), truncate_length=truncate_length,
                                 no_arr=no_arr, no_str=no_str, field_type=ftype)
        return out
    if isinstance(value, (bytes, bytearray)) and len(value) != 1:
        value = list(value)
    if isinstance(value, array.array) or hasattr(value, 'tolist'):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        if no_arr:
            return f'<sequence type: {_element_type(field_type)}, length: {len(value)}>'
        items = list(value)
        cut = truncate_length is not None and len(items) > truncate_length
        if cut:
            items = items[:truncate_length]
        items = [to_plain(v, truncate_length=truncate_length, no_arr=no_arr, no_str=no_str)
                 for v in items]
        return items + ['...'] if cut else items
    if isinstance(value, str):
        if no_str:
            return f'<string length: {len(value)}>'
        if truncate_length is not None and len(value) > truncate_length:
            return value[:truncate_length] + '...'
        return value
    if isinstance(value, (bytes, bytearray)):  # a single 'byte' field
        return value[0]
    return value


def message_to_yaml(msg, *, truncate_length: int | None = DEFAULT_TRUNCATE_LENGTH,
                    no_arr: bool = False, no_str: bool = False,
                    flow_style: bool = False) -> str:
    """The YAML ros2 topic echo prints for a message (ends with a newline)."""
    return yaml.safe_dump(to_plain(msg, truncate_length=truncate_length, no_arr=no_arr,
                                   no_str=no_str),
                          default_flow_style=flow_style, sort_keys=False, allow_unicode=True,
                          width=2**31 - 1)


def select_field(msg, path: str | None):
    """The value at ``path`` ('a.b.c') in ``msg``; AttributeError naming the part if absent."""
    if not path:
        return msg
    value = msg
    for part in path.split('.'):
        if not is_message(value) or part not in value.get_fields_and_field_types():
            raise AttributeError(f"Invalid field value '{path}': no field '{part}'")
        value = getattr(value, part)
    return value


def format_echo(value, args) -> str:
    """One echoed message (or field) followed by '---', as ros2 topic echo prints it."""
    trunc = None if args.full_length else args.truncate_length
    if is_message(value) or isinstance(value, (list, tuple, array.array)) or \
            hasattr(value, 'tolist'):
        text = message_to_yaml(value, truncate_length=trunc, no_arr=args.no_arr,
                               no_str=args.no_str, flow_style=args.flow_style)
    else:
        text = f'{to_plain(value, truncate_length=trunc, no_str=args.no_str)}\n'
    return text + '---'


class RateStats:
    """ros2 topic hz's statistics over a window of message arrival times (ns)."""

    def __init__(self, window: int = DEFAULT_WINDOW_SIZE):
        self.window = window
        self.periods: list[int] = []
        self.last: int | None = None
        self.last_printed: int | None = None

    def add(self, t_ns: int) -> None:
        """A message arrived at ``t_ns`` (a time going backwards resets the statistics)."""
        if self.last is None or t_ns < self.last:
            self.periods = []
        else:
            self.periods.append(t_ns - self.last)
            if self.window and len(self.periods) > self.window:
                del self.periods[0]
        self.last = t_ns

    def due(self) -> bool:
        """A report is due: at least one second of message time since the last one."""
        if not self.periods or self.last is None:
            return False
        if self.last_printed is None:
            self.last_printed = self.last
            return False
        return self.last >= self.last_printed + 10**9

    def summary(self) -> tuple[float, float, float, float, int] | None:
        """(rate Hz, min s, max s, population std dev s, number of periods), or None."""
        n = len(self.periods)
        if not n:
            return None
        mean = sum(self.periods) / n
        std = math.sqrt(sum((x - mean) ** 2 for x in self.periods) / n)
        return (1e9 / mean if mean > 0 else 0.0, min(self.periods) * 1e-9,
                max(self.periods) * 1e-9, std * 1e-9, n)

    def report(self) -> str | None:
        """The two lines ros2 topic hz prints, if one is due (and marks it printed)."""
        if not self.due():
            return None
        self.last_printed = self.last
        return format_hz(*self.summary())


def format_hz(rate: float, min_s: float, max_s: float, std_s: float, window: int) -> str:
    """'average rate: R' and the min/max/std dev/window line, as ros2 topic hz prints them."""
    return (f'average rate: {rate:.3f}\n\tmin: {min_s:.3f}s max: {max_s:.3f}s '
            f'std dev: {std_s:.5f}s window: {window}')


# ---------------------------------------------------------------------------------------------
# ROS side
# ---------------------------------------------------------------------------------------------

def _cli_node(verb: str):
    import rclpy
    from rclpy.node import Node
    rclpy.init(args=[sys.argv[0]])
    return rclpy, Node(f'_ros2cli_{verb}_{os.getpid()}', enable_rosout=False,
                       start_parameter_services=False)


def _spin_for(rclpy, node, seconds: float) -> None:
    end = time.monotonic() + seconds
    while rclpy.ok() and (left := end - time.monotonic()) > 0:
        rclpy.spin_once(node, timeout_sec=min(left, 0.05))


def _topics(node, include_hidden: bool) -> list[tuple[str, list[str]]]:
    return sorted((name, types) for name, types in node.get_topic_names_and_types()
                  if include_hidden or not any(p.startswith('_') for p in name.split('/')))


def list_topics(args) -> int:
    from rclpy.executors import ExternalShutdownException
    rclpy, node = _cli_node('topic_list')
    try:
        _spin_for(rclpy, node, args.spin_time)
        for name, types in _topics(node, args.include_hidden_topics):
            print(f'{name} [{", ".join(types)}]' if args.show_types else name)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _resolve_type(rclpy, node, topic: str) -> str | None:
    """The type of ``topic``, waiting for it to appear (None if interrupted)."""
    warned = False
    while rclpy.ok():
        for name, types in node.get_topic_names_and_types():
            if name == topic:
                if len(types) > 1:
                    raise RuntimeError(f"Cannot echo topic '{topic}', as it contains more than "
                                       f"one type: [{', '.join(types)}]")
                return types[0]
        if not warned:
            print(f'WARNING: topic [{topic}] does not appear to be published yet',
                  file=sys.stderr)
            warned = True
        rclpy.spin_once(node, timeout_sec=0.1)
    return None


def _adapted_profile(rclpy, node, topic: str, spin_time: float, depth: int,
                     reliability: str | None, durability: str | None):
    from swarm_analysis import recorder
    from swarm_analysis.core import bagio
    end = time.monotonic() + spin_time
    while rclpy.ok() and not node.get_publishers_info_by_topic(topic) and \
            time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    offers, _ = recorder.publisher_offers(node, topic)
    # no publisher yet: best-effort + volatile matches whatever offer comes
    request = bagio.subscription_qos(offers, topic) if offers else bagio.QosRequest(
        bagio.QosReliability.BEST_EFFORT, bagio.QosDurability.VOLATILE)
    if reliability:
        request = request._replace(reliability=bagio.QosReliability[reliability.upper()])
    if durability:
        request = request._replace(durability=bagio.QosDurability[durability.upper()])
    return recorder.profile_from_request(request, max(depth, 1))


def echo(args) -> int:
    from rclpy.executors import ExternalShutdownException
    topic = args.topic_name if args.topic_name.startswith('/') else '/' + args.topic_name
    limit = 1 if args.once else args.times
    rclpy, node = _cli_node('topic_echo')
    status = 0
    try:
        from swarm_analysis import recorder
        msgtype = args.message_type or _resolve_type(rclpy, node, topic)
        if msgtype is None:
            return 0
        try:
            cls = recorder.message_class(msgtype)
        except (ImportError, AttributeError, ValueError):
            print(f"The message type '{msgtype}' is invalid", file=sys.stderr)
            return 1
        select_field(cls(), args.field)  # fail now on a bad --field
        profile = _adapted_profile(rclpy, node, topic, args.spin_time, args.qos_depth,
                                   args.qos_reliability, args.qos_durability)
        received = 0

        def on_message(msg):
            nonlocal received
            if limit and received >= limit:
                return
            received += 1
            print(format_echo(select_field(msg, args.field), args), flush=True)

        node.create_subscription(cls, topic, on_message, profile)
        while rclpy.ok() and not (limit and received >= limit):
            rclpy.spin_once(node, timeout_sec=0.1)
    except AttributeError as exc:
        print(str(exc).strip('"'), file=sys.stderr)
        status = 1
    except RuntimeError as exc:
        print(exc, file=sys.stderr)
        status = 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return status


def hz(args) -> int:
    from rclpy.clock import Clock, ClockType
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import qos_profile_sensor_data
    topic = args.topic_name if args.topic_name.startswith('/') else '/' + args.topic_name
    rclpy, node = _cli_node('topic_hz')
    try:
        from swarm_analysis import recorder
        msgtype = _resolve_type(rclpy, node, topic)
        if msgtype is None:
            return 0
        try:
            cls = recorder.message_class(msgtype)
        except (ImportError, AttributeError, ValueError):
            print(f"The message type '{msgtype}' is invalid", file=sys.stderr)
            return 1
        clock = Clock(clock_type=ClockType.SYSTEM_TIME) if args.use_wtime else node.get_clock()
        stats = RateStats(args.window_size)

        def on_message(_data):
            now = clock.now().nanoseconds
            if now == 0:  # ROS time not started (sim time without /clock)
                return
            stats.add(now)

        # raw: only arrival times are needed; best-effort matches every publisher
        node.create_subscription(cls, topic, on_message, qos_profile_sensor_data, raw=True)
        while rclpy.ok():
            rclpy.spin_once(node, timeout_sec=0.1)
            text = stats.report()
            if text:
                print(text, flush=True)
    except RuntimeError as exc:
        print(exc, file=sys.stderr)
        return 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
