"""opinion_listener: print the swarm opinions it hears, one JSON object a line.

Subscriptions:
    /swarm/broadcast (swarm_msgs/Opinion, best-effort)
Parameters:
    count (int, default 0): exit after this many messages; 0 = run until interrupted.
    timeout_s (double, default 0.0): exit after this long (wall time, s); 0 = no limit.
Output (stdout): {"sender_id": int, "seq": int, "value": int, "kind": int, "stamp": float}
Exit status 0 if ``count`` messages arrived (or count = 0), 1 on timeout before that.
"""

import json
import sys
import time

from rcl_interfaces.msg import IntegerRange, ParameterDescriptor, ParameterType
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from swarm_msgs.msg import Opinion
from swarm_robot import qos


class OpinionListener(Node):

    def __init__(self, **kwargs):
        super().__init__('opinion_listener', **kwargs)
        self.declare_parameter('count', 0, ParameterDescriptor(
            description='exit after this many messages (0 = never)',
            type=ParameterType.PARAMETER_INTEGER,
            integer_range=[IntegerRange(from_value=0, to_value=1000000000, step=1)],
            read_only=True))
        self.declare_parameter('timeout_s', 0.0, ParameterDescriptor(
            description='exit after this long, s (0 = never)',
            type=ParameterType.PARAMETER_DOUBLE, read_only=True))
        self.count = self.get_parameter('count').value
        self.timeout_s = self.get_parameter('timeout_s').value
        self.received = []
        self.create_subscription(Opinion, '/swarm/broadcast', self._on_opinion, qos.BROADCAST)

    def _on_opinion(self, msg: Opinion):
        rec = {'sender_id': msg.sender_id, 'seq': msg.seq, 'value': msg.value,
               'kind': msg.kind, 'stamp': msg.stamp.sec + msg.stamp.nanosec * 1e-9}
        self.received.append(rec)
        print(json.dumps(rec), flush=True)

    @property
    def satisfied(self) -> bool:
        return self.count > 0 and len(self.received) >= self.count


def main(args=None):
    rclpy.init(args=args)
    node = None
    status = 0
    try:
        node = OpinionListener()
        start = time.monotonic()
        while rclpy.ok() and not node.satisfied:
            rclpy.spin_once(node, timeout_sec=0.1)
            if node.timeout_s > 0 and time.monotonic() - start > node.timeout_s:
                status = 0 if node.count == 0 else 1
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == '__main__':
    sys.exit(main())
