"""Small helpers shared by the project's nodes (parameters from specs, lifetime)."""

from __future__ import annotations

import ctypes
import math
import os
import re
import signal
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from swarm_robot.core.params import check, ParamSpec, yaml_problem


def descriptor(spec: ParamSpec, read_only: bool = True) -> ParameterDescriptor:
    """A ParameterDescriptor with the type, range and description of a core ParamSpec."""
    d = ParameterDescriptor(description=spec.description, read_only=read_only)
    kind = spec.kind.rstrip('s') if spec.kind in ('floats', 'ints') else spec.kind
    bounded = spec.lo is not None and spec.hi is not None and math.isfinite(spec.lo) \
        and math.isfinite(spec.hi)
    if kind == 'float':
        d.type = (ParameterType.PARAMETER_DOUBLE if spec.kind == 'float'
                  else ParameterType.PARAMETER_DOUBLE_ARRAY)
        if bounded:
            d.floating_point_range = [FloatingPointRange(from_value=float(spec.lo),
                                                         to_value=float(spec.hi))]
    elif kind == 'int':
        d.type = (ParameterType.PARAMETER_INTEGER if spec.kind == 'int'
                  else ParameterType.PARAMETER_INTEGER_ARRAY)
        if bounded:
            d.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi),
                                            step=1)]
    elif kind == 'bool':
        d.type = ParameterType.PARAMETER_BOOL
    else:
        d.type = ParameterType.PARAMETER_STRING
        if spec.choices:
            d.additional_constraints = 'one of: ' + ', '.join(spec.choices)
    return d


def declare(node, specs: dict[str, ParamSpec], defaults: dict[str, Any] | None = None,
            read_only: bool = True) -> dict[str, Any]:
    """Declare each spec as a parameter of ``node`` and return the values, each checked.

    The default is ``defaults[name]`` if given, else the spec's own; an optional string
    setting that is '' reads as None. A bad value raises the spec's ValueError (which
    ``run_node`` reports as one line).
    """
    out = {}
    for name, spec in specs.items():
        default = (defaults or {}).get(name, spec.default)
        if default is None and spec.kind == 'str':
            default = ''
        if isinstance(default, tuple):
            default = list(default)
        given = node._parameter_overrides.get(name)  # from the command line or a file
        if given is not None:
            if spec.kind == 'float' and given.type_ == Parameter.Type.INTEGER:
                # a whole number for a double (eta: 1500 in a YAML file) is that double
                node._parameter_overrides[name] = Parameter(name, value=float(given.value))
            else:
                try:
                    check(name, given.value, spec)  # our message, not rcl's, for a bad one
                except ValueError:
                    if not (spec.optional and given.value == ''):
                        raise
        node.declare_parameter(name, default, descriptor(spec, read_only))
        value = node.get_parameter(name).value
        if spec.optional and value == '':
            value = None
        out[name] = check(name, value, spec)
    return out


def plain(name: str, ptype: int, description: str, lo=None, hi=None,
          read_only: bool = True) -> ParameterDescriptor:
    """A ParameterDescriptor for a node's own parameter."""
    d = ParameterDescriptor(description=description, type=ptype, read_only=read_only)
    if lo is not None and ptype == ParameterType.PARAMETER_DOUBLE:
        d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi))]
    elif lo is not None and ptype == ParameterType.PARAMETER_INTEGER:
        d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
    return d


def die_with_parent() -> None:
    """If SWARM_DIE_WITH_PARENT is set, ask Linux to SIGTERM this process when its parent dies.

    The trial scripts set it, so that no node outlives a script that was killed outright.
    """
    if not os.environ.get('SWARM_DIE_WITH_PARENT'):
        return
    try:
        libc = ctypes.CDLL('libc.so.6', use_errno=True)
        pr_set_pdeathsig = 1
        libc.prctl(pr_set_pdeathsig, signal.SIGTERM)
    except OSError:
        pass
    if os.getppid() == 1:  # the parent is already gone
        os.kill(os.getpid(), signal.SIGTERM)


class RejectLog:
    """Warn about a rejected input at most once per ``period_s`` of wall time per reason (so
    that one flood does not hide another reason), with the count so far."""

    def __init__(self, node, period_s: float = 5.0):
        self.node = node
        self.period_s = float(period_s)
        self._last: dict[str, float] = {}
        self.counts: dict[str, int] = {}

    def __call__(self, reason: str, what: str) -> None:
        import time

        self.counts[reason] = self.counts.get(reason, 0) + 1
        now = time.monotonic()
        if now - self._last.get(reason, -math.inf) >= self.period_s:
            self._last[reason] = now
            self.node.get_logger().warning(
                f'rejected ({reason}, {self.counts[reason]} so far): {what}')


def guard_clock(node, guard, on_reject) -> None:
    """Put ``guard`` (a ``core.guard.ClockGuard``) in front of ``node``'s sim time: the
    /clock subscription of rclpy's TimeSource is replaced by one that hands a time on only
    when ``guard.accept`` takes it, and calls ``on_reject(reason, t)`` for one it does not.

    rclpy has no hook for this: the TimeSource's own subscription (``_clock_sub``) is swapped
    for ours, with its QoS (best-effort, depth 1), so that it also unsubscribes ours.
    """
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock as ClockMsg

    ts = node._time_source
    if ts._clock_sub is None:
        return

    def on_clock(msg):
        t = msg.clock.sec + msg.clock.nanosec * 1e-9
        reason = guard.accept(t)
        if reason is None:
            ts.clock_callback(msg)
        else:
            on_reject(reason, t)

    node.destroy_subscription(ts._clock_sub)
    ts._clock_sub = node.create_subscription(
        ClockMsg, '/clock', on_clock, QoSProfile(depth=1,
                                                 reliability=ReliabilityPolicy.BEST_EFFORT))


UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'   # rmw's node name of an endpoint not yet matched to a node


class IntruderWatch:
    """Once a wall second, the publishers of some topics, against who may publish there.

    ``allowed`` maps a topic to the node names that may publish on it (any namespace ``/``),
    or to a predicate ``(node_name, namespace) -> bool``. A publisher not allowed is reported
    once, by ``on_intruder(topic, 'namespace/node_name')``, and kept in ``seen`` (topic ->
    set of names). DDS cannot tell which message a publisher sent, so this names intruders;
    it does not filter their messages.
    """

    def __init__(self, node, allowed: dict, on_intruder, period_s: float = 1.0):
        from rclpy.clock import Clock, ClockType

        self.node = node
        self.allowed = {t: (a if callable(a) else
                            (lambda name, ns, a=tuple(a): name in a and ns == '/'))
                        for t, a in allowed.items()}
        self.on_intruder = on_intruder
        self.seen: dict[str, set] = {}
        self._gids: set = set()
        self.timer = node.create_timer(period_s, self.check,
                                       clock=Clock(clock_type=ClockType.STEADY_TIME))

    def foreign(self, topic: str) -> list:
        """The publishers on ``topic`` that may not publish there (graph endpoint infos).

        An endpoint whose node the graph does not name yet (discovery sends the two apart)
        is judged once it is named.
        """
        ok = self.allowed[topic]
        return [e for e in self.node.get_publishers_info_by_topic(topic)
                if e.node_name != UNKNOWN_NODE and not ok(e.node_name, e.node_namespace)]

    def check(self) -> None:
        for topic in self.allowed:
            for e in self.foreign(topic):
                gid = (topic, bytes(e.endpoint_gid))
                if gid in self._gids:
                    continue
                self._gids.add(gid)
                who = f"{e.node_namespace.rstrip('/')}/{e.node_name}"
                self.seen.setdefault(topic, set()).add(who)
                self.on_intruder(topic, who)



def to_time(t: float):
    """The builtin_interfaces/Time of ``t`` seconds, rounded to the nanosecond (clamped at 0).

    Rounded as a whole: t = 3.9999999999999996 (80 steps of 0.05 s added up) is 4 s, not
    3 s + a nanosecond field that wrapped to 0 (a clock that jumped back a second).
    """
    from builtin_interfaces.msg import Time
    sec, nanosec = divmod(max(0, int(round(t * 1e9))), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def make_executor(node):
    """The executor every node of the project spins on: rclpy's EventsExecutor (set
    SWARM_EXECUTOR=single for the SingleThreadedExecutor)."""
    from rclpy.experimental import EventsExecutor
    kind = os.environ.get('SWARM_EXECUTOR', 'events')
    if kind not in ('events', 'single'):
        raise ValueError(f"SWARM_EXECUTOR={kind!r} is not allowed: use 'events' or 'single'")
    ex = (EventsExecutor if kind == 'events' else SingleThreadedExecutor)(context=node.context)
    ex.add_node(node)
    return ex


def spin(node, until=None, poll_s: float = 0.1) -> None:
    """Spin ``node`` until its context shuts down (SIGINT/SIGTERM) or ``until()`` is true.

    On the EventsExecutor a callback costs a fraction of the CPU time the
    SingleThreadedExecutor needs (docs/live-trial.md has the measurements). It is driven by
    ``spin_until_future_complete`` on a future nobody completes, ``poll_s`` at a time: in the
    rclpy 7.1.6 wheels installed here its ``spin()`` never fires a timer, busy-spins a core and
    does not return on shutdown, and ``spin_once`` costs about half as much again per callback
    (it returns to Python after each one). ``until`` is checked every ``poll_s``.
    """
    from rclpy.task import Future
    ex = make_executor(node)
    events = not isinstance(ex, SingleThreadedExecutor)
    try:
        while node.context.ok() and (until is None or not until()):
            if events:
                ex.spin_until_future_complete(Future(), timeout_sec=poll_s)
            else:
                ex.spin_once(timeout_sec=poll_s)
    except Exception:
        # a SIGINT/SIGTERM shuts the context down under the executor; that is a normal stop
        if node.context.ok():
            raise
    finally:
        ex.shutdown()


def one_line(exc: BaseException) -> str:
    """The message of ``exc`` on one line (rcl's errors span several, with C source places)."""
    text = ' '.join(str(exc).split())
    return re.sub(r',? at \S+\.c:\d+', '', text).strip() or type(exc).__name__


def check_params_files(argv) -> None:
    """Every ``--params-file`` after ``--ros-args`` exists and is a YAML mapping (else a
    ValueError naming it), so that rcl does not fail on it with its own multi-line log."""
    import yaml

    argv = list(argv)
    for k, arg in enumerate(argv[:-1]):
        if arg != '--params-file':
            continue
        path = argv[k + 1]
        try:
            with open(path, encoding='utf-8') as fh:
                data = yaml.safe_load(fh)
        except OSError as exc:
            raise ValueError(f'--params-file {path!r}: cannot read it: '
                             f'{exc.strerror or exc}') from None
        except yaml.YAMLError as exc:
            raise ValueError(f'--params-file {path!r} is not valid YAML'
                             f'{yaml_problem(exc)}') from None
        if not isinstance(data, dict):
            raise ValueError(f"--params-file {path!r}: expected a mapping like '/**: "
                             "ros__parameters: ...'")


def config_errors() -> tuple:
    """What a bad parameter, a bad file or bad ROS arguments raise while a node starts up."""
    from rclpy.exceptions import ParameterException, ParameterUninitializedException
    import yaml

    return (ValueError, OSError, yaml.YAMLError, ParameterException,
            ParameterUninitializedException)


def run_node(name: str, factory, args=None, loop=None, on_exit=None, errors: tuple = ()) -> int:
    """The Jazzy main() of every node of the project (STYLE.md 9), written once.

    ``factory()`` builds the node after ``rclpy.init``; ``loop(node)`` runs it (default:
    ``spin``) and may return an exit code; ``on_exit(node)`` runs before the node is destroyed
    (a last log line). Ctrl-C and SIGTERM end it cleanly (exit 0). Bad ROS arguments (a
    missing or unreadable ``--params-file``), a bad parameter or a bad file named by one end
    it with one line on stderr, ``<name>: <what was wrong and what is allowed>``, and exit code
    2. Any other error, and any error once the node runs (a bug in a callback), prints its
    traceback and exits 1. ``errors`` adds exception types that mean a bad setting (a
    package's own, such as a bag error).
    """
    import sys
    import traceback

    import rclpy
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.executors import ExternalShutdownException

    die_with_parent()
    node = None
    code = 0
    try:
        try:
            check_params_files(sys.argv if args is None else args)
        except ValueError as exc:
            print(f'{name}: {exc}', file=sys.stderr)
            return 2
        try:
            rclpy.init(args=args)
        except RCLError as exc:
            print(f'{name}: bad ROS arguments: {one_line(exc)}', file=sys.stderr)
            return 2
        try:
            node = factory()
        except config_errors() + tuple(errors) as exc:
            print(f'{name}: {one_line(exc)}', file=sys.stderr)
            return 2
        code = (loop or spin)(node) or 0
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        traceback.print_exc()
        code = 1
    finally:
        if node is not None:
            if on_exit is not None:
                on_exit(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return code
