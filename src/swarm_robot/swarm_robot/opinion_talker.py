"""opinion_talker: broadcast a fixed sequence of swarm opinions (a radio check and a demo).

Publishes ``count`` ``swarm_msgs/Opinion`` messages on ``/swarm/broadcast`` (best-effort QoS, as
the robots do), with seq = 1..count and value = the bits of ``pattern`` repeated, once
``subscribers`` subscriptions have matched (or after ``wait_s``), then exits.

Publications:
    /swarm/broadcast (swarm_msgs/Opinion, best-effort)
Parameters:
    sender_id (int, default 1): the sender id written into every message, 1..65535.
    count (int, default 20): how many messages to send, 1..1000000.
    rate_hz (double, default 20.0): sending rate, Hz, (0, 10000].
    pattern (string, default '0110'): the values sent, cycled; only '0' and '1'.
    subscribers (int, default 1): how many matched subscriptions to wait for, 1..1000.
    wait_s (double, default 10.0): how long to wait for them before sending anyway, s.
    settle_s (double, default 0.5): after a subscriber is seen, wait this long before sending,
        s: discovery is not symmetric, and a best-effort sample sent before the reader has
        matched the writer is lost.
"""

import sys

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from swarm_msgs.msg import Opinion
from swarm_robot import qos


def opinion_values(pattern: str, count: int) -> list[int]:
    """The values to send: ``pattern`` cycled to ``count`` bits."""
    if not pattern or set(pattern) - {'0', '1'}:
        raise ValueError(f"pattern={pattern!r} is not allowed: use only '0' and '1', at least one")
    return [int(pattern[i % len(pattern)]) for i in range(count)]


class OpinionTalker(Node):

    def __init__(self, **kwargs):
        super().__init__('opinion_talker', **kwargs)
        ro = dict(read_only=True)
        self.declare_parameter('sender_id', 1, ParameterDescriptor(
            description='sender id written into each message',
            type=ParameterType.PARAMETER_INTEGER,
            integer_range=[IntegerRange(from_value=1, to_value=65535, step=1)], **ro))
        self.declare_parameter('count', 20, ParameterDescriptor(
            description='number of messages', type=ParameterType.PARAMETER_INTEGER,
            integer_range=[IntegerRange(from_value=1, to_value=1000000, step=1)], **ro))
        self.declare_parameter('rate_hz', 20.0, ParameterDescriptor(
            description='sending rate, Hz', type=ParameterType.PARAMETER_DOUBLE,
            floating_point_range=[FloatingPointRange(from_value=0.001, to_value=10000.0)], **ro))
        self.declare_parameter('pattern', '0110', ParameterDescriptor(
            description="values sent, cycled ('0'/'1')", type=ParameterType.PARAMETER_STRING,
            **ro))
        self.declare_parameter('subscribers', 1, ParameterDescriptor(
            description='matched subscriptions to wait for', type=ParameterType.PARAMETER_INTEGER,
            integer_range=[IntegerRange(from_value=1, to_value=1000, step=1)], **ro))
        self.declare_parameter('wait_s', 10.0, ParameterDescriptor(
            description='wait for a subscriber, s', type=ParameterType.PARAMETER_DOUBLE, **ro))
        self.declare_parameter('settle_s', 0.5, ParameterDescriptor(
            description='wait after discovery, s', type=ParameterType.PARAMETER_DOUBLE, **ro))
        g = self.get_parameter
        self._settle_s = g('settle_s').value
        self._seen = None
        self._sender = g('sender_id').value
        self._values = opinion_values(g('pattern').value, g('count').value)
        self._wait_s = g('wait_s').value
        self._subscribers = g('subscribers').value
        self._seq = 0
        self._pub = self.create_publisher(Opinion, '/swarm/broadcast', qos.BROADCAST)
        self._start = self.get_clock().now()
        self.done = False
        self.create_timer(1.0 / g('rate_hz').value, self._tick)

    def _tick(self):
        if self.done:
            return
        now = self.get_clock().now()
        if self._seq == 0:
            waited = (now - self._start).nanoseconds * 1e-9
            if self._seen is None:
                matched = self._pub.get_subscription_count()
                if matched < self._subscribers and waited < self._wait_s:
                    return
                self._seen = now
            if (now - self._seen).nanoseconds * 1e-9 < self._settle_s:
                return
        msg = Opinion()
        msg.stamp = self.get_clock().now().to_msg()
        msg.sender_id = self._sender
        msg.seq = self._seq + 1
        msg.value = self._values[self._seq]
        msg.kind = Opinion.KIND_OBSERVATION
        self._pub.publish(msg)
        self._seq += 1
        if self._seq == len(self._values):
            self.get_logger().info(f'sent {self._seq} opinions')
            self.done = True


def main(args=None):
    rclpy.init(args=args)
    node = None
    try:
        node = OpinionTalker()
        while rclpy.ok() and not node.done:
            rclpy.spin_once(node, timeout_sec=0.1)
        # linger briefly so the last best-effort samples leave the writer's queue
        for _ in range(5):
            rclpy.spin_once(node, timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, ParameterException) as exc:
        print(f'opinion_talker: {exc}', file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
