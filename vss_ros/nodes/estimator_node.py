"""estimator: EKF + update law over joint_states and command -> estimate, diagnostics.

The derivatives come from the state variable filter. With ``svf_source: internal`` (the
default) the estimator runs the SVF node's own filter (``svf.GridSvf``, same kernel, same
``wn`` and ``svf_damping`` parameters) over the joint_states it receives: a sample is
estimated the moment it arrives, with no second message to wait for, and the offline replay
(which recomputes the SVF from the recorded joint_states) is equal to it by construction.
The svf node and its topic stay for everyone else (plots, recordings, other consumers).
At 1 kHz the extra subscription and the wait for the svf message were a third of the
estimator's CPU and most of its latency (README, the live graph).

With ``svf_source: topic`` it takes the ``svf`` topic instead, and the filter's ``wn`` and
``svf_damping`` (the contact and change detectors allow for its delay) are the svf node's
(``svf_node``): asked for at start through its parameter services and followed through
``/parameter_events`` when they are retuned there. Inputs are synchronised by
stamp on the rig's sample grid, never by arrival order (``alignment.SampleAligner``; this node
converts the messages and steps the estimator): sample k is processed when its
joint_states and its svf message (same stamp) are both in, or, if the svf message has not
come within ``svf_wait_samples`` later samples, without it (the update law and the SVF
velocity are skipped for that sample; WARN). A joint_states sample missing
from the grid is a prediction-only step (WARN). No joint_states for ``stale_timeout`` s is an
ERROR on ``/diagnostics``; the rig file's wall place taken as exact (``wall_rest_std`` 0)
that the data reject is a WARN naming the offset (mm), and learnt from then on. A sample
also waits (at most ``command_wait_samples`` later samples) for the command that acts over
its interval to be final. The command used from t(k) to t(k+1) is chosen with the same rule
as the offline replay (``pipeline.command_index``), so a recorded run replays to the same numbers.

Output ``estimate`` (sensor_msgs/JointState): name = ``estimator.STATE_NAMES`` (r, r_dot, q1, q2,
kvsa, kw, dw, wall_rest, q1_error), position = posterior mean, effort = posterior variance, stamp =
sample time.
"""
from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
from rcl_interfaces.msg import ParameterDescriptor, ParameterEvent
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import qos_profile_parameter_events
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from vss_ros.alignment import AlignedStep, SampleAligner
from vss_ros.controller import q1_reference
from vss_ros.estimator import Estimator, EstimatorConfig, State, STATE_NAMES
from vss_ros.estimator.disruption import gap_slots
from vss_ros.nodes.common import (
    accept,
    boolean,
    declare_rig,
    double,
    integer,
    PIPELINE_QOS,
    read_or_warn,
    refuse,
    spin_node,
)
from vss_ros.nodes.conversions import status
from vss_ros.nodes.joint_state_cdr import JointStateDecoder, JointStateEncoder
from vss_ros.pipeline import command_shift
from vss_ros.rig import load_rig, Rig
from vss_ros.settings import check, defaults, PARAMETERS, to_configs
from vss_ros.svf import CHANNELS, GridSvf, StateVariableFilter, SVF_NAMES, SvfConfig, unflatten
from vss_ros.update_law import N_UL, wall_torque_rate

SVF_PARAMETERS = ('wn', 'svf_damping')
TUNABLES = tuple(p for p in PARAMETERS if p.name not in (*SVF_PARAMETERS, 'sensor_delay'))
SVF_TUNABLES = tuple(p for p in PARAMETERS if p.name in SVF_PARAMETERS)
SVF_SOURCES = ('internal', 'topic')
NO_UL = np.full(N_UL, np.nan)
# the counters (in ``stats``, on /diagnostics) of inputs not taken as a recording has them,
# so that an offline replay differs: what each counts
INPUT_LOSSES = {
    'missing_joint_states': 'joint_states samples missing (predicted only)',
    'late_command': 'samples estimated before their command came (command_wait_samples ran '
                    'out)',
    'missing_svf': 'samples without their svf message',
    'bad_messages': 'messages refused',
}


class EstimatorNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('estimator', namespace=kwargs.pop('namespace', '/vsa'), **kwargs)
        self.rig = declare_rig(self)
        init = defaults()
        self.svf_source = self.declare_parameter(
            'svf_source', 'internal',
            ParameterDescriptor(description='where the derivatives come from: internal (the '
                                'SVF run here on joint_states) or topic (the svf topic)',
                                read_only=True)).value
        if self.svf_source not in SVF_SOURCES:
            raise SystemExit(f'estimator: svf_source must be one of {SVF_SOURCES}, '
                             f'got {self.svf_source!r}')
        self.tunables = TUNABLES + (SVF_TUNABLES if self.svf_source == 'internal' else ())
        # with svf_source topic: the svf node's filter, once known (else the defaults)
        self.svf_config = SvfConfig()
        self.svf_known: set[str] = set()
        for p in self.tunables:
            value = init[p.name]
            if p.low is None:
                self.declare_parameter(p.name, bool(value), boolean(p.description))
            elif p.integer:
                self.declare_parameter(p.name, int(value),
                                       integer(p.description, int(p.low), int(p.high)))
            else:
                self.declare_parameter(p.name, float(value),
                                       double(p.description, p.unit, p.low, p.high))
        self.declare_parameter('stale_timeout', 0.5,
                               double('inputs older than this are stale (ERROR)', 's', 0.01,
                                      60.0))
        self.declare_parameter('svf_wait_samples', 2,
                               integer('samples to wait for an svf message', 0, 100))
        # 10: after a host stall the samples come in a burst and the controller's commands,
        # one delivery behind, fall more than a few samples back
        self.declare_parameter('command_wait_samples', 10,
                               integer('samples to wait for the command that acts over a '
                                       'sample interval', 0, 100))
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)
        config, svf = self._configs()
        self.est = Estimator(self.rig, config, svf)
        self.grid = GridSvf(StateVariableFilter(svf.wn, svf.a, self.rig.ts,
                                                channels=len(CHANNELS)),
                            restart_after=gap_slots(config.disruption_gap, self.rig.ts))
        self.phys = self.rig.physics_array()
        # the command acting over [t(k), t(k+1)) is the last one stamped <= t(k) + the shift
        self.align = SampleAligner(
            self.rig.sample_rate, command_shift(self.rig),
            svf_filter=self.grid if self.svf_source == 'internal' else None,
            svf_wait=self.get_parameter('svf_wait_samples').value,
            command_wait=self.get_parameter('command_wait_samples').value)
        self.load_kernels(self.rig)      # (again, cheaply, after spin_nodes: direct
                                         # constructions, vss graph and tests, need it too)
        self.read_joints = JointStateDecoder(CHANNELS)
        self.read_cmd = JointStateDecoder(('q1', 'q2'), 'velocity')
        self.read_svf = JointStateDecoder(SVF_NAMES)
        self.write = JointStateEncoder(STATE_NAMES, ('position', 'effort'))
        self.enabled = True
        self._reset_streams()
        self.pub = self.create_publisher(JointState, 'estimate', PIPELINE_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(JointState, 'joint_states', self._on_joints, PIPELINE_QOS,
                                 raw=True)
        self.create_subscription(JointState, 'command', self._on_command, PIPELINE_QOS,
                                 raw=True)
        if self.svf_source == 'topic':
            self.create_subscription(JointState, 'svf', self._on_svf, PIPELINE_QOS, raw=True)
            self._follow_svf_node()
        self.create_service(Trigger, '~/reset', self._srv_reset)
        self.create_service(SetBool, '~/enable', self._srv_enable)
        self.create_timer(1.0, self._diagnostics)

    @staticmethod
    def load_kernels(rig: Rig | None = None) -> None:
        """Load (or, on a first start, compile: about 15 s) the estimator's kernels by
        running one sample at rest through an SVF grid and an estimator of ``rig`` (the
        rig file's by default). Before the first live sample: that sample took longer than
        the 200-deep queue lasts at 400 Hz (33 samples lost in one run). And before rclpy
        takes the signals (``spin_nodes``): a SIGTERM then ends the process at once (it
        waited for the compiler, 10.5 s after the signal)."""
        rig = rig or load_rig()
        svf = SvfConfig()
        grid = GridSvf(StateVariableFilter(svf.wn, svf.a, rig.ts, channels=len(CHANNELS)))
        est = Estimator(rig)
        q1 = q1_reference(rig, 400.0)
        z = np.array([0.0, q1, 0.0, 0.0])
        states = unflatten(np.zeros(len(SVF_NAMES)))
        states[0, 1] = q1                 # the SVF state at rest: q1 is held, all else 0
        ul = wall_torque_rate(states, rig.physics_array(), est.config.belt_anticipation)
        est.step(z, np.zeros(2), ul)
        est.predict(np.zeros(2), NO_UL)
        grid.step(0, z[:3])

    # parameters -----------------------------------------------------------------------
    def _configs(self) -> tuple[EstimatorConfig, SvfConfig]:
        config, svf = to_configs({p.name: self.get_parameter(p.name).value
                                  for p in self.tunables})
        return config, (svf if self.svf_source == 'internal' else self.svf_config)

    def _follow_svf_node(self) -> None:
        """Take the svf node's ``wn``, ``svf_damping``: asked for once its parameter
        services are up, then from its parameter events."""
        name = self.declare_parameter(
            'svf_node', 'svf',
            ParameterDescriptor(description='with svf_source topic: the node behind the svf '
                                'topic, whose wn and svf_damping are followed (relative '
                                'names are in its namespace)', read_only=True)).value
        ns = self.get_namespace().rstrip('/')
        self.svf_node = name if name.startswith('/') else f'{ns}/{name}'
        self.svf_client = AsyncParameterClient(self, self.svf_node)
        self.svf_request = None
        self.create_subscription(ParameterEvent, '/parameter_events', self._on_parameter_event,
                                 qos_profile_parameter_events)
        self.svf_timer = self.create_timer(0.2, self._ask_svf_node)

    def _ask_svf_node(self) -> None:
        if self.svf_request is None and self.svf_client.services_are_ready():
            self.svf_request = self.svf_client.get_parameters(list(SVF_PARAMETERS))
            self.svf_request.add_done_callback(self._on_svf_parameters)

    def _on_svf_parameters(self, future) -> None:
        if future.exception() is not None:      # asked again at the next tick
            self.get_logger().warn(f'{self.svf_node}: no answer for wn, svf_damping '
                                   f'({future.exception()})', throttle_duration_sec=5.0)
            self.svf_request = None
            return
        self.svf_timer.cancel()
        values = [parameter_value_to_python(v) for v in future.result().values]
        # a value already seen in an event is newer than this answer
        self._take_svf({n: v for n, v in zip(SVF_PARAMETERS, values)
                        if n not in self.svf_known})

    def _on_parameter_event(self, event: ParameterEvent) -> None:
        if event.node != self.svf_node:
            return
        self._take_svf({p.name: parameter_value_to_python(p.value)
                        for p in (*event.new_parameters, *event.changed_parameters)
                        if p.name in SVF_PARAMETERS})

    def _take_svf(self, values: dict) -> None:
        if not values:
            return
        current = {'wn': self.svf_config.wn, 'svf_damping': self.svf_config.a}
        current.update(values)
        try:
            _, svf = to_configs(current)
        except ValueError as exc:
            self.get_logger().warn(f'{self.svf_node}: {exc}; keeping Wn = '
                                   f'{self.svf_config.wn:g} rad/s, a = {self.svf_config.a:g}')
            return
        self.svf_known.update(values)
        self.svf_config = svf
        self.est.configure(self.est.given, svf)
        self.get_logger().info(f'following {self.svf_node}: Wn = {svf.wn:g} rad/s, '
                               f'a = {svf.a:g}')

    def _validate(self, params):
        values = {p.name: self.get_parameter(p.name).value for p in self.tunables}
        for p in params:
            if p.name in values:
                reason = check(p.name, p.value)
                if reason:
                    return refuse(reason)
                values[p.name] = p.value
        try:
            to_configs(values)
        except ValueError as exc:
            return refuse(str(exc))
        return accept()

    def _apply(self, params) -> None:
        if any(p.name in {t.name for t in self.tunables} for p in params):
            config, svf = self._configs()
            self.est.configure(config, svf)
            if self.svf_source == 'internal':
                self.grid.filter.retune(svf.wn, svf.a)
            self.grid.restart_after = gap_slots(config.disruption_gap, self.rig.ts)
            changed = ', '.join(f'{p.name}={p.value}' for p in params)
            self.get_logger().info(f'estimator retuned: {changed}')
        for p in params:
            if p.name == 'svf_wait_samples':
                self.align.svf_wait = p.value
            elif p.name == 'command_wait_samples':
                self.align.command_wait = p.value

    # services ---------------------------------------------------------------------------
    def _reset_streams(self) -> None:
        self.align.reset()
        self.processed = 0
        self.bad_messages = 0       # unreadable here; the aligner counts those it refuses
        self.window = {'joint_states': 0, 'svf': 0, 'missing_joint_states': 0,
                       'missing_svf': 0, 'disruptions': 0}
        self.last_joint_wall = time.monotonic()
        self.last_svf_wall = time.monotonic()

    @property
    def stats(self) -> dict[str, int]:
        """Counts since the last reset (on ``/diagnostics``): samples processed, and the
        inputs lost (``INPUT_LOSSES``) and SVF outputs that came too late."""
        c = self.align.counts
        return {'processed': self.processed, 'missing_joint_states': c.missing_samples,
                'missing_svf': c.missing_svf, 'late_svf': c.late_svf,
                'late_command': c.late_command, 'bad_messages': self.bad_messages + c.refused}

    def _srv_reset(self, request, response):
        self.est.reset()
        self._reset_streams()
        response.success = True
        response.message = 'estimator reset: the next sample starts from Kw = kw0, Dw = dw0'
        self.get_logger().info(response.message)
        return response

    def _srv_enable(self, request, response):
        if request.data and not self.enabled:
            self.est.reset()
            self._reset_streams()
        self.enabled = bool(request.data)
        response.success = True
        response.message = 'estimator enabled (fresh start)' if self.enabled else \
            'estimator disabled: inputs are ignored until enabled again'
        return response

    # inputs -----------------------------------------------------------------------------
    def _on_joints(self, msg: bytes) -> None:
        if not self.enabled:
            return
        read = read_or_warn(self, self.read_joints, msg, 'joint_states')
        if read is None:
            self.bad_messages += 1
            return
        t, z = read
        self.last_joint_wall = time.monotonic()
        self.window['joint_states'] += 1
        self._estimate(self.align.add_sample(t, z))

    def _on_svf(self, msg: bytes) -> None:
        if not self.enabled:
            return
        read = read_or_warn(self, self.read_svf, msg, 'svf')
        if read is None:
            self.bad_messages += 1
            return
        t, values = read
        self.last_svf_wall = time.monotonic()
        self.window['svf'] += 1
        self._estimate(self.align.add_svf(t, unflatten(values)))

    def _on_command(self, msg: bytes) -> None:
        read = read_or_warn(self, self.read_cmd, msg, 'command')
        if read is None:
            self.bad_messages += 1
            return
        t, u = read
        # stored while disabled too; a sample may be waiting for this command
        self._estimate(self.align.add_command(t, u, drain=self.enabled))

    # the estimator step -------------------------------------------------------------------
    def _estimate(self, steps: list[AlignedStep]) -> None:
        """Step the estimator through the aligned ``steps`` (in slot order). The missing
        samples are one warning per call: a throttled log call costs about a millisecond,
        and one per slot of a re-home's gap (150 to 600 slots) held the composed graph's
        executor, the controller's and the bridge's callbacks with it, for up to 0.4 s."""
        missing = []
        for s in steps:
            if s.z is not None:
                self._step(s.t, s.z, s.u, s.svf)
                continue
            missing.append(s.t)
            if self.est.initialised:
                self.est.predict(s.u, NO_UL)
        if missing:
            self.window['missing_joint_states'] += len(missing)
            what = (f'sample at t={missing[0]:.3f} s' if len(missing) == 1 else
                    f'{len(missing)} samples from t={missing[0]:.3f} s')
            self.get_logger().warn(f'joint_states {what} missing: predict only',
                                   throttle_duration_sec=2.0)

    def _step(self, t: float, z: np.ndarray, u: np.ndarray, svf: np.ndarray | None) -> None:
        if svf is None:
            self.window['missing_svf'] += 1
            self.get_logger().warn(f'no svf message for t={t:.3f} s: update law and SVF '
                                   'velocity skipped this sample', throttle_duration_sec=2.0)
            zz = np.array([z[0], z[1], z[2], np.nan])
            ul = NO_UL
        else:
            zz = np.array([z[0], z[1], z[2], svf[1, 0]])
            ul = wall_torque_rate(svf, self.phys, self.est.config.belt_anticipation)
        before = self.est.disruptions
        x, P = self.est.step(zz, u, ul)
        if self.est.disruptions > before:
            self.window['disruptions'] += 1
            self.get_logger().warn(
                f'joint_states resumed after a gap of {self.est.last_gap:.3f} s (a watchdog '
                'trip or a re-home?): kinematic states and SVF restarted from this sample, '
                'the wall kept; re-converging')
        self.processed += 1
        self.last_x, self.last_var = x, np.diag(P)
        self.pub.publish(self.write.encode(t, x, self.last_var))

    # diagnostics ------------------------------------------------------------------------
    def _diagnostics(self) -> None:
        now = time.monotonic()
        timeout = self.get_parameter('stale_timeout').value
        inputs = [('joint_states', self.last_joint_wall)]
        if self.svf_source == 'topic':
            inputs.append(('svf', self.last_svf_wall))
        stale = [name for name, last in inputs if now - last > timeout]
        w = self.window
        if not self.enabled:
            level, message = DiagnosticStatus.OK, 'disabled'
        elif stale:
            level = DiagnosticStatus.ERROR
            message = (f'stale inputs: {", ".join(stale)} silent for more than {timeout:g} s; '
                       'is the plant or bridge running?')
        elif w['disruptions'] or self.est.settling:
            level = DiagnosticStatus.WARN
            message = (f'disruption: joint_states resumed after a gap of '
                       f'{self.est.last_gap:.3f} s (a watchdog trip or a re-home?); kinematic '
                       'states and SVF restarted, the wall kept; re-converging')
        elif w['missing_joint_states'] or w['missing_svf']:
            level = DiagnosticStatus.WARN
            message = (f'{w["missing_joint_states"]} joint_states and {w["missing_svf"]} svf '
                       'messages missing in the last second: predicted only')
        elif self.est.place_rejected:
            level = DiagnosticStatus.WARN
            message = ("the data reject the rig file's wall place (declared exact: "
                       f'wall_rest_std 0): the wall is {1e3 * self.est.place_offset:+.1f} mm '
                       'from it; learning it')
        else:
            level, message = DiagnosticStatus.OK, 'estimating'
        values = {'joint_states_rate': w['joint_states'], 'svf_rate': w['svf'],
                  'contact': self.est.contact if self.est.initialised else False,
                  'nis_mean': f'{self.est.nis_mean:.3f}',
                  'torque_noise': f'{self.est.torque_noise:.4g}', **self.stats,
                  'disruptions': self.est.disruptions}
        if self.svf_source == 'topic':
            values['svf_wn'] = f'{self.svf_config.wn:g}'
            values['svf_damping'] = f'{self.svf_config.a:g}'
            values['svf_parameters'] = (f'from {self.svf_node}' if self.svf_known else
                                        f'defaults ({self.svf_node} not reached)')
        if self.est.initialised and hasattr(self, 'last_x'):
            values['kw'] = f'{self.last_x[State.KW]:.2f}'
            values['kw_std'] = f'{math.sqrt(max(self.last_var[State.KW], 0.0)):.2f}'
            values['dw'] = f'{self.last_x[State.DW]:.3f}'
            values['dw_std'] = f'{math.sqrt(max(self.last_var[State.DW], 0.0)):.3f}'
            values['wall_rest'] = f'{self.last_x[State.WALL_REST]:.5f}'
            values['wall_place_rejected'] = self.est.place_rejected
            if self.est.place_rejected:
                values['wall_place_offset_mm'] = f'{1e3 * self.est.place_offset:+.2f}'
            values['wall_starts'] = self.est.wall_starts
            values['periods_repeated'] = self.est.periods_repeated
            values['wall_changes'] = self.est.wall_changes
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [status(f'{self.get_fully_qualified_name()}: inputs', level, message,
                             values)]
        self.pub_diag.publish(arr)
        self.latest_status = arr.status[0]
        for key in w:
            w[key] = 0


def main(args=None) -> None:
    spin_node(EstimatorNode, args)


if __name__ == '__main__':
    main()

