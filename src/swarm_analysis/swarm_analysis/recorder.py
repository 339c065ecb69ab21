"""recorder: record live topics to a rosbag2 folder (MCAP or sqlite3) through rosbags.

The stand-in for ``ros2 bag record`` (``ros2 bag record`` of the project's front end runs this
node in-process). It polls the graph, subscribes *raw* to every topic it is asked for once that
topic has a publisher, with a QoS that matches every publisher (best-effort if any publisher is
best-effort, transient-local if all are, so latched samples are caught), and writes the CDR
bytes with the node clock's time (sim time with ``use_sim_time``). The publishers' offered QoS
profiles and type hash go into the bag, so a player can restore them. The bag is written by
``swarm_analysis.core.bagio`` (no algorithm here).

Nothing it subscribed to is dropped on its side: a subscription callback only stamps the bytes
and queues them; a writer thread writes them to the bag (the executor never waits for the
disk), and every subscription keeps ``RECORD_DEPTH`` messages in its history. What the
publishers sent and it did not receive is counted: every subscription listens for the
middleware's message-lost event (gaps in a publisher's sequence numbers). Per topic, the
messages received, the messages lost that way and the publishers seen go into metadata.yaml
(``custom_data``, shown by ``ros2 bag info``) at every flush and at the end.

Every ``flush_period_s`` the writer thread makes the bag complete on disk (the MCAP file with
its summary and footer, and metadata.yaml): a SIGKILL loses at most that much, and what is on
disk opens in any MCAP reader without repair. SIGINT / SIGTERM write the rest and close the bag.

Which topics (rosbag2's rules): ``all`` (or ``topics`` and ``regex`` both empty) records every
topic that has a publisher, /rosout and /parameter_events included, hidden topics only with
``include_hidden``; ``exclude_topics`` and ``exclude_regex`` remove topics in every mode. The
recorder's own node publishes no /rosout (``enable_rosout=False``), so its log lines never end
up in the bag it writes; they go to the console.

Subscriptions:
    every selected topic (its own type, raw, QoS adapted to the publishers)
    /clock (rosgraph_msgs/Clock) when use_sim_time is true (the node's time source)
Publications: none (no /rosout either).
Parameters (all read-only):
    output (string, default ''): the bag folder to create; '' = rosbag2_YYYY_MM_DD-HH_MM_SS in
        the working directory. It must not exist.
    topics (string[], default unset = []): topics to record; empty with regex empty = all.
    all (bool, default false): record every topic, whatever ``topics`` says.
    regex (string, default ''): also record topics matching this regular expression.
    exclude_topics (string[], default []): never record these.
    exclude_regex (string, default ''): never record topics matching this expression.
    include_hidden (bool, default false): also record hidden topics when recording all.
    storage (string, default 'mcap'): 'mcap' or 'sqlite3'.
    discovery_period_s (double, default 0.1): graph polling period, s (wall time), [0.01, 60].
    flush_period_s (double, default 1.0): durability period, s (wall time), [0.01, 3600].
    use_sim_time (bool, default false): stamp messages with /clock time (standard parameter).
Exit status: 0 after a clean stop (SIGINT/SIGTERM), 2 on a bad parameter or output folder.
"""

from __future__ import annotations

from collections import deque
from datetime import datetime
import functools
import importlib
import signal
import sys
import threading
import time

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterType
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from swarm_analysis.core import bagio
from swarm_robot.node_utils import run_node

# history kept by a recording subscription: a Python callback can fall behind a burst
RECORD_DEPTH = 1000
# rosbag2's playback history (KEEP_LAST 10)
PLAYBACK_DEPTH = 10


def qos_from_profile(profile: QoSProfile) -> bagio.Qos:
    """An rclpy QoSProfile (as get_publishers_info_by_topic reports it) as a rosbags Qos."""
    return bagio.qos_from_values(
        history=int(profile.history), depth=int(profile.depth),
        reliability=int(profile.reliability), durability=int(profile.durability),
        deadline_ns=profile.deadline.nanoseconds, lifespan_ns=profile.lifespan.nanoseconds,
        liveliness=int(profile.liveliness),
        liveliness_lease_duration_ns=profile.liveliness_lease_duration.nanoseconds,
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


def profile_from_request(request: bagio.QosRequest, depth: int) -> QoSProfile:
    """A KEEP_LAST ``depth`` rclpy profile with the request's reliability and durability."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy(int(request.reliability.value)),
                      durability=DurabilityPolicy(int(request.durability.value)))


def publisher_offers(node: Node, topic: str) -> tuple[list[bagio.Qos], set[str]]:
    """The offered QoS profiles and the RIHS01 type hashes of the publishers of ``topic``."""
    infos = node.get_publishers_info_by_topic(topic)
    hashes = {str(i.topic_type_hash) for i in infos}
    return [qos_from_profile(i.qos_profile) for i in infos], \
        {h for h in hashes if h.startswith('RIHS01_')}


def message_class(msgtype: str):
    """The Python class of 'pkg/msg/Name' (ImportError / AttributeError if not installed)."""
    pkg, kind, name = bagio.normalize_msgtype(msgtype).split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


class Recorder(Node):
    """Record the selected topics of the graph into one bag (see the module docstring)."""

    def __init__(self, node_name: str = 'recorder', **kwargs):
        kwargs.setdefault('enable_rosout', False)
        super().__init__(node_name, **kwargs)
        ro = dict(read_only=True)
        string = ParameterType.PARAMETER_STRING

        def period(desc, lo, hi):
            return ParameterDescriptor(
                description=desc, type=ParameterType.PARAMETER_DOUBLE,
                floating_point_range=[FloatingPointRange(from_value=lo, to_value=hi)], **ro)

        self.declare_parameter('output', '', ParameterDescriptor(
            description="bag folder to create ('' = rosbag2_<date>)", type=string, **ro))
        self.declare_parameter('topics', Parameter.Type.STRING_ARRAY, ParameterDescriptor(
            description='topics to record (unset/empty with regex empty = all)', **ro))
        self.declare_parameter('all', False, ParameterDescriptor(
            description='record every topic', type=ParameterType.PARAMETER_BOOL, **ro))
        self.declare_parameter('regex', '', ParameterDescriptor(
            description='also record topics matching this regular expression', type=string,
            **ro))
        self.declare_parameter('exclude_topics', Parameter.Type.STRING_ARRAY,
                               ParameterDescriptor(description='never record these', **ro))
        self.declare_parameter('exclude_regex', '', ParameterDescriptor(
            description='never record topics matching this expression', type=string, **ro))
        self.declare_parameter('include_hidden', False, ParameterDescriptor(
            description='also record hidden topics when recording all',
            type=ParameterType.PARAMETER_BOOL, **ro))
        self.declare_parameter('storage', 'mcap', ParameterDescriptor(
            description="'mcap' or 'sqlite3'", type=string, **ro))
        self.declare_parameter('discovery_period_s', 0.1, period(
            'graph polling period, s', 0.01, 60.0))
        self.declare_parameter('flush_period_s', 1.0, period(
            'period of making the data durable, s', 0.01, 3600.0))
        output = self.get_parameter('output').value or bagio.default_bag_name(datetime.now())
        self.options = bagio.RecordOptions(
            output=output, topics=tuple(self._string_array('topics')),
            all=self.get_parameter('all').value, regex=self.get_parameter('regex').value,
            exclude_topics=tuple(self._string_array('exclude_topics')),
            exclude_regex=self.get_parameter('exclude_regex').value,
            include_hidden=self.get_parameter('include_hidden').value,
            storage=self.get_parameter('storage').value,
            discovery_period_s=self.get_parameter('discovery_period_s').value,
            flush_period_s=self.get_parameter('flush_period_s').value)
        self._writer = bagio.BagWriter(self.options.output, storage=self.options.storage)
        self._writer.open()
        self._subs: dict[str, object] = {}
        self._requests: dict[str, bagio.QosRequest] = {}
        self._publisher_counts: dict[str, int] = {}
        self._publishers_seen: dict[str, int] = {}
        self._received: dict[str, int] = {}
        self._lost: dict[str, int] = {}
        self._skipped: set[str] = set()
        self._polls = 0
        self._closed = False
        # the executor's callbacks append, the writer thread pops (deque ends are thread-safe)
        self._queue: deque = deque()
        self._lock = threading.Lock()       # the bag writer: add_topic here, writes there
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._write_loop, name='recorder-writer',
                                        daemon=True)
        self._thread.start()
        # wall-clock timer: with use_sim_time it must run before /clock exists
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self.options.discovery_period_s, self.discover, clock=steady)
        what = 'all topics' if self.options.everything else ', '.join(
            list(self.options.topics) + ([f're:{self.options.regex}'] if self.options.regex
                                         else []))
        self.get_logger().info(f"Recording {what} to '{self.options.output}' "
                               f'({self.options.storage})')

    def _string_array(self, name: str) -> list[str]:
        try:
            return list(self.get_parameter(name).value or [])
        except ParameterUninitializedException:
            return []

    @property
    def counts(self) -> dict[str, int]:
        """Messages written to the bag so far, per subscribed topic."""
        with self._lock:
            return self._writer.counts

    @property
    def stats(self) -> dict:
        """Per topic: messages received, messages the middleware reported lost, publishers."""
        # the executor thread may add a topic meanwhile: iterate over a copy of the names
        return {'topics': {topic: {'received': self._received.get(topic, 0),
                                   'lost': self._lost.get(topic, 0),
                                   'publishers': self._publishers_seen.get(topic, 0)}
                           for topic in list(self._subs)},
                'lost': 'messages a publisher sent that never arrived (gaps in its sequence '
                        'numbers, reported by the middleware)'}

    @property
    def subscribed_topics(self) -> list[str]:
        """The topics being recorded."""
        return list(self._subs)

    def discover(self) -> None:
        """Subscribe to every selected topic that has appeared since the last poll."""
        if self._closed:
            return
        # new publishers of recorded topics (a QoS this recording may not match) are looked
        # for once a second: counting the publishers of every topic at each poll costs a busy
        # graph (25 robots: ~130 topics) more than the messages do
        self._polls += 1
        check = self._polls % max(1, round(1.0 / self.options.discovery_period_s)) == 0
        for topic, types in self.get_topic_names_and_types():
            if topic in self._skipped or not self.options.wants(topic):
                continue
            if topic in self._subs:
                if check:
                    self._check_new_publishers(topic)
                continue
            offers, hashes = publisher_offers(self, topic)
            if not offers:
                continue  # rosbag2 records topics that have a publisher
            self._subscribe(topic, types, offers, hashes)

    def _subscribe(self, topic, types, offers, hashes) -> None:
        log = self.get_logger()
        msgtype = types[0]
        if len(types) > 1:
            log.warning(f'{topic} has several types {types}: recording {msgtype}')
        try:
            cls = message_class(msgtype)
        except (ImportError, AttributeError, ValueError) as exc:
            log.warning(f'not recording {topic}: no Python type {msgtype} here ({exc})')
            self._skipped.add(topic)
            return
        request = bagio.subscription_qos(offers, topic)
        for warning in request.warnings:
            log.warning(warning)
        published = hashes.pop() if len(hashes) == 1 else None
        try:
            with self._lock:
                computed = self._writer.add_topic(topic, msgtype, offered_qos=offers,
                                                  type_hash=published)
        except bagio.TypeNotFoundError as exc:
            log.warning(f'not recording {topic}: {exc}')
            self._skipped.add(topic)
            return
        if published and computed != published:
            log.warning(f'{topic}: the {msgtype} definition installed here hashes to '
                        f'{computed}, the publisher reports {published}: the bag records the '
                        "publisher's; readers will reject the definition")
        self._received[topic] = 0
        self._lost[topic] = 0
        self._publishers_seen[topic] = len(offers)
        self._subs[topic] = self.create_subscription(
            cls, topic, functools.partial(self._on_message, topic),
            profile_from_request(request, RECORD_DEPTH), raw=True,
            event_callbacks=SubscriptionEventCallbacks(
                message_lost=functools.partial(self._on_lost, topic),
                use_default_callbacks=False))
        self._requests[topic] = request
        self._publisher_counts[topic] = len(offers)
        log.info(f"Subscribed to topic '{topic}' ({msgtype}, "
                 f'{request.reliability.name.lower()}, {request.durability.name.lower()})')

    def _check_new_publishers(self, topic: str) -> None:
        n = self.count_publishers(topic)
        self._publishers_seen[topic] = max(self._publishers_seen[topic], n)
        if n <= self._publisher_counts[topic]:
            self._publisher_counts[topic] = n
            return
        self._publisher_counts[topic] = n
        offers, _ = publisher_offers(self, topic)
        request = self._requests[topic]
        bad = [q for q in offers
               if (request.reliability == bagio.QosReliability.RELIABLE
                   and q.reliability == bagio.QosReliability.BEST_EFFORT)
               or (request.durability == bagio.QosDurability.TRANSIENT_LOCAL
                   and q.durability != bagio.QosDurability.TRANSIENT_LOCAL)]
        if bad:
            self.get_logger().warning(
                f'{topic}: a new publisher offers a QoS this recording does not match '
                f'({len(bad)} of {len(offers)}): its messages are not recorded')

    def _on_message(self, topic: str, data: bytes) -> None:
        self._received[topic] += 1
        self._queue.append((topic, self.get_clock().now().nanoseconds, data))

    def _on_lost(self, topic: str, status) -> None:
        self._lost[topic] = int(status.total_count)
        self.get_logger().warning(
            f'{topic}: {status.total_count_change} message(s) sent by a publisher never '
            f'arrived ({status.total_count} in all)', throttle_duration_sec=5.0)

    def _drain(self) -> None:
        with self._lock:
            while self._queue:
                self._writer.write(*self._queue.popleft())

    def _write_loop(self) -> None:
        period = self.options.flush_period_s
        next_flush = time.monotonic() + period
        while not self._stop.wait(min(0.05, period)):
            try:
                self._drain()
                if time.monotonic() >= next_flush:
                    self.flush()
                    next_flush = time.monotonic() + period
            except Exception as exc:  # noqa: BLE001 - a full disk must not kill the thread
                self.get_logger().error(f'writing the bag failed: {exc}',
                                        throttle_duration_sec=5.0)

    def flush(self) -> None:
        """Write what is queued and make the bag complete on disk now."""
        self._drain()
        with self._lock:
            self._writer.set_stats(self.stats)
            self._writer.flush()

    def close(self) -> dict[str, int]:
        """Stop recording, write the index and metadata.yaml, log the summary; idempotent."""
        if self._closed:
            return self.counts
        self._closed = True
        for sub in self._subs.values():
            self.destroy_subscription(sub)
        self._stop.set()
        self._thread.join()
        self._drain()
        with self._lock:
            self._writer.set_stats(self.stats)
            self._writer.close()
        counts = self.counts
        lost = self._lost
        lines = [f'  {topic}: {n}' + (f' ({lost[topic]} lost)' if lost.get(topic) else '')
                 for topic, n in counts.items()]
        self.get_logger().info(
            f"Recording stopped: {sum(counts.values())} messages on {len(counts)} topics in "
            f"'{self.options.output}'" + ('\n' + '\n'.join(lines) if lines else ''))
        return counts


def _ignore_stop_signals() -> None:
    """While the bag is being closed, a second Ctrl-C / SIGTERM must not interrupt it."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            signal.signal(sig, signal.SIG_IGN)
        except (ValueError, OSError):  # not the main thread
            pass


def main(args=None, *, parameter_overrides: list[Parameter] | None = None,
         node_name: str = 'recorder') -> int:
    """Run the recorder until SIGINT/SIGTERM; returns the exit status (2: a bad parameter or
    output folder, one line on stderr)."""
    def close(node):
        _ignore_stop_signals()
        node.close()

    return run_node(node_name, lambda: Recorder(node_name,
                                                parameter_overrides=parameter_overrides or []),
                    args, on_exit=close, errors=(bagio.BagError,))

if __name__ == '__main__':
    sys.exit(main())
