"""Small helpers shared by the project's nodes (parameters from specs, lifetime)."""

from __future__ import annotations

import ctypes
import os
import signal

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType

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



def spin(node) -> None:
    """Spin ``node`` on rclpy's SingleThreadedExecutor (or, with SWARM_EXECUTOR=events, on the
    EventsExecutor).

    The EventsExecutor of the rclpy 7.1.6 wheels installed here never fires a timer from
    ``spin()`` and busy-spins a core (seen for wall, steady and sim-time timers; shared/
    ENVIRONMENT.md had seen it work elsewhere), so it is not the default.
    """
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor
    single = os.environ.get('SWARM_EXECUTOR', 'single') != 'events'
    ex = (SingleThreadedExecutor if single else EventsExecutor)(context=node.context)
    ex.add_node(node)
    try:
        ex.spin()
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
