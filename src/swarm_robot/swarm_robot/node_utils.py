"""Small helpers shared by the project's nodes (parameters from specs, lifetime)."""

from __future__ import annotations

import ctypes
import os
import signal

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.executors import SingleThreadedExecutor

from swarm_robot.core.params import ParamSpec


def descriptor(spec: ParamSpec, read_only: bool = True) -> ParameterDescriptor:
    """A ParameterDescriptor with the type, range and description of a core ParamSpec."""
    d = ParameterDescriptor(description=spec.description, read_only=read_only)
    if spec.kind == 'float':
        d.type = ParameterType.PARAMETER_DOUBLE
        lo = -1e300 if spec.lo is None else float(spec.lo)
        hi = 1e300 if spec.hi is None else float(spec.hi)
        d.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi)]
    elif spec.kind == 'int':
        d.type = ParameterType.PARAMETER_INTEGER
        d.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi), step=1)]
    elif spec.kind == 'bool':
        d.type = ParameterType.PARAMETER_BOOL
    else:
        d.type = ParameterType.PARAMETER_STRING
        d.additional_constraints = 'one of: ' + ', '.join(spec.choices)
    return d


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


def run_node(name: str, factory, args=None, loop=None, on_exit=None) -> int:
    """The Jazzy main() of every node of the project (STYLE.md 9), written once.

    ``factory()`` builds the node after ``rclpy.init``; ``loop(node)`` runs it (default:
    ``spin``) and may return an exit code; ``on_exit(node)`` runs before the node is destroyed
    (a last log line). Ctrl-C and SIGTERM end it cleanly; a bad parameter ends it with one line
    on stderr naming it, and exit code 2.
    """
    import sys

    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException

    die_with_parent()
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = factory()
        code = (loop or spin)(node) or 0
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, ParameterException) as exc:
        print(f'{name}: {exc}', file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            if on_exit is not None:
                on_exit(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return code
