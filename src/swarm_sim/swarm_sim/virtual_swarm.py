"""virtual_swarm: the physical swarm's stand-in, virtual robots and their USB radio gateway.

Runs ``n_robots`` virtual robots (swarm_sim.core.gateway.VirtualRobot: the firmware's protocol
behaviour) and the nRF24 gateway (RadioSim: one shared channel, downlink in ACK payloads)
behind a pseudo-terminal at ``pty_link``, where ``radio_bridge -p port:=<pty_link>`` opens it
as it would open a real gateway's /dev/serial/by-id link. Their sensors and motors are the
simulated arena of ``sim_node`` (core.live.LiveSim through core.gateway.WorldSource): for the
same seed, the same pattern, start poses, motor offsets and sensor streams; the wheel commands
that reach a robot over the radio drive its body in the World. Everything runs in wall-clock
time at the real-time factor ``rtf`` (1.0: as physical robots do; with another factor give
radio_bridge the same ``time_scale``).

The node has no topics and no services besides its parameters: its only interface to the ROS
graph is through radio_bridge, as with real robots. (The arena's tile map reaches /arena
through radio_bridge's ``world_file``, as for a physical arena.)

Unplugging the USB cable, for tests of the bridge's recovery: SIGUSR1 unplugs the gateway (the
pty and the link disappear; the robots keep running and what they send meanwhile is lost, as
with a real gateway), SIGUSR2 plugs it back in (a new pty behind the same link); the runtime
parameter ``plugged`` does the same.

Parameters (read-only unless noted; the trial's shared parameter file provides the first
five):
    n_robots (int, 1..250, default 5): robots 1..n.
    seed (int, default 0): trial 0 of this seed, as sim_node and the batch engine.
    fill (double, [0, 1], default 0.48); world_file (string, default ''): a world.txt pattern
        instead of a random one.
    sensor (string, 'ideal' | 'accelerometer', default 'ideal'): the accelerometer stream.
    dt (double, 0.001..0.2, default 0.05): physics step, s.
    pty_link (string, required): path of the symlink to the pty.
    rtf (double, 0.1..10, default 1.0): real-time factor.
    accel_chunk_s (double, 0.001..1, default 0.05): period at which the World synthesises
        accelerometer samples, s (the World runs at most this far ahead of the radio).
    tof_period_s (double, default 0.05), pose_period_s (double, default 0.1): as sim_node.
    radio_loss (double, [0, 1], default 0.0): per-attempt loss probability of the channel.
    clock_ppm (double, 0..1000, default 30.0): robots' crystal errors are uniform in +-ppm.
    plugged (bool, default true, changeable at run time): whether the gateway is plugged in.
"""

from __future__ import annotations

import signal
import sys

from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter

from swarm_robot.node_utils import declare, run_node, spin
from swarm_sim.core.gateway import ChannelParams, make_sim, VirtualGateway, WorldSource
from swarm_sim.core.live import LiveSim
from swarm_sim.core.world import WorldConfig
from swarm_sim.node_params import PLUGGED, VIRTUAL_SWARM_SPECS


class VirtualSwarm(Node):
    """The node; see the module docstring for its interface."""

    def __init__(self, **kwargs):
        # the World keeps its own time: never wait for a /clock, whatever the shared file says
        kwargs['parameter_overrides'] = [p for p in kwargs.get('parameter_overrides', [])
                                         if p.name != 'use_sim_time']
        kwargs['parameter_overrides'].append(Parameter('use_sim_time', value=False))
        super().__init__('virtual_swarm', **kwargs)
        v = declare(self, VIRTUAL_SWARM_SPECS)
        declare(self, {'plugged': PLUGGED}, read_only=False)
        g = v.__getitem__
        link = g('pty_link')
        if not link:
            raise ValueError("pty_link='' is not allowed: give -p pty_link:=PATH")
        self.n = int(g('n_robots'))
        self.seed = int(g('seed'))
        cfg = WorldConfig(n_robots=self.n, fill=float(g('fill')),
                          pattern_file=g('world_file'), dt=float(g('dt')))
        live = LiveSim(cfg, accel_model=g('sensor'), accel_chunk_s=g('accel_chunk_s'),
                       tof_period_s=g('tof_period_s'), pose_period_s=g('pose_period_s'))
        self.world = WorldSource(live, self.seed)
        sim = make_sim(self.n, self.world, self.world.on_command,
                       ChannelParams(loss=float(g('radio_loss'))), seed=self.seed,
                       clock_ppm=float(g('clock_ppm')))
        self.rtf = float(g('rtf'))
        self.gw = VirtualGateway(sim, link, time_scale=self.rtf)
        self.want_plugged = True
        self.unplugs = 0
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.gw.start()
        # a wall timer: applies plug changes and watches the gateway thread; it also returns
        # control to Python often, so that the signal handlers run promptly
        self.create_timer(0.05, self._poll, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f'{self.n} virtual robots on {self.gw.port}, seed {self.seed}, '
            f'f={live.world.pattern.mean():.2f}, sensor {g("sensor")}, rtf {self.rtf}')

    def _on_set_parameters(self, params) -> SetParametersResult:
        for p in params:
            if p.name == 'plugged':
                if not isinstance(p.value, bool):
                    return SetParametersResult(successful=False,
                                               reason=f'plugged={p.value!r} must be a bool')
                self.want_plugged = p.value
        return SetParametersResult(successful=True)

    def request_plugged(self, plugged: bool) -> None:
        """Ask for the gateway to be (un)plugged; applied by the next poll (any thread)."""
        self.want_plugged = bool(plugged)

    def _poll(self) -> None:
        if self.gw.error is not None:
            self.get_logger().error(f'the virtual gateway stopped: {self.gw.error!r}')
            rclpy.try_shutdown(context=self.context)
            return
        want = self.want_plugged
        if want == self.gw.plugged:
            return
        if self.get_parameter('plugged').value != want:      # a signal asked: keep in step
            self.set_parameters([Parameter('plugged', value=want)])
        t = self.gw.sim_time()
        if want:
            self.gw.replug()
            self.get_logger().info(f'replugged the gateway at t={t:.3f} s ({self.gw.port})')
        else:
            self.gw.unplug()
            self.unplugs += 1
            self.get_logger().warning(f'unplugged the gateway at t={t:.3f} s')

    def summary(self) -> str:
        """One line of what happened, for the log at exit."""
        c = self.gw.sim.counters
        sent = sum(sum(r.sent.values()) for r in self.gw.sim.robots)
        return (f'stopped at t={self.gw.sim_time():.2f} s (World t={self.world.time:.2f} s, '
                f'{self.world.steps} steps): payloads sent {sent}, received by the gateway '
                f'{c.rx_packets}, lost on air {c.lost_packets}, frames from the PC '
                f'{c.serial_in} (+{c.serial_bad} bad), downlink delivered {c.tx_loaded}, '
                f'wheel commands applied {self.world.commands_received}, unplugs '
                f'{self.unplugs}')

    def destroy_node(self):
        """Stop the gateway (its pty and link disappear), then destroy the node."""
        self.gw.stop()
        return super().destroy_node()


def main(args=None):
    """Entry point: ``ros2 run swarm_sim virtual_swarm --ros-args -p pty_link:=PATH``."""
    node = None
    pending = []

    def on_signal(sig, _frame):
        # installed before the node exists (a signal then must not kill the process)
        if node is None:
            pending.append(sig == signal.SIGUSR2)
        else:
            node.request_plugged(sig == signal.SIGUSR2)

    def make():
        nonlocal node
        node = VirtualSwarm()
        if pending:
            node.request_plugged(pending[-1])
        return node

    def loop(n):
        spin(n)
        return 1 if n.gw.error is not None else 0

    for sig in (signal.SIGUSR1, signal.SIGUSR2):
        signal.signal(sig, on_signal)
    return run_node('virtual_swarm', make, args, loop=loop,
                    on_exit=lambda n: n.get_logger().info(n.summary()))

if __name__ == '__main__':
    sys.exit(main())
