"""``vss graph``: the whole live graph on the simulated plant, recorded, summarised, replayed.

``--device emulator`` replaces plant_sim by the serial bridge talking to the device emulator
(``vss device``, its own process) over a pseudo-terminal; ``--port PATH`` runs the bridge
against any device (the rig). Everything downstream of joint_states is the same.

By default the five nodes (plant_sim, controller, svf, estimator, recorder) are composed in
one process on one EventsExecutor: intra-process hops cost no extra process wake-ups, which
on a 2-core machine keeps the sample-to-estimate latency lowest (see
``benchmarks/graph_latency.py``). ``--processes`` runs each node as its own process through the
same entry points ``ros2 run`` uses. ``--view`` adds the ``view`` node (Foxglove WebSocket
server on 127.0.0.1, ``--view-port``).
"""
from __future__ import annotations

import gc
import os
from pathlib import Path
import random
import subprocess
import sys
import tempfile
import time

import numpy as np


def localhost_env(env: dict | None = None) -> dict:
    """DDS stays on this machine: loopback discovery, a domain of this run's own."""
    env = os.environ if env is None else env
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 100)))
    return env


class Monitor:
    """Collects the live estimates and the ground truth for the summary (a helper node)."""

    def __init__(self, node) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import JointState

        from vss_ros.nodes.common import PIPELINE_QOS
        from vss_ros.nodes.conversions import to_sec
        from vss_ros.nodes.estimator_node import INPUT_LOSSES
        self.to_sec = to_sec
        self.losses = INPUT_LOSSES         # the estimator's counters, described
        self.est: list[tuple] = []
        self.truth: dict[float, tuple] = {}
        self.inputs: dict[str, int] = {}   # the estimator's input counters (diagnostics)
        node.create_subscription(JointState, '/vsa/estimate', self._on_est,
                                 PIPELINE_QOS)
        node.create_subscription(JointState, '/vsa/ground_truth', self._on_truth, 10)
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 10)

    def _on_est(self, msg) -> None:
        self.est.append((self.to_sec(msg.header.stamp), *msg.position, *msg.effort))

    def _on_truth(self, msg) -> None:
        names = list(msg.name)
        self.truth[round(self.to_sec(msg.header.stamp), 6)] = (
            msg.position[names.index('kw')], msg.position[names.index('dw')],
            msg.position[names.index('contact')])

    def _on_diag(self, msg) -> None:
        for st in msg.status:
            if st.name.endswith('estimator: inputs'):
                for kv in st.values:
                    if kv.key in self.losses:
                        self.inputs[kv.key] = int(kv.value)

    def arrays(self):
        e = np.array(self.est) if self.est else np.zeros((0, 15))
        return e


def _node_params(args, rig_file: str) -> dict[str, list]:
    from rclpy.parameter import Parameter
    common = [Parameter('rig_file', value=rig_file)]
    # start once controller, svf, estimator and recorder listen to joint_states, then a
    # little more for the estimate's own subscribers
    start_delay = 2.0 if args.processes else 1.5
    return {
        'plant': common + [Parameter('wall_stiffness', value=float(args.wall_stiffness)),
                           Parameter('wall_damping', value=float(args.wall_damping)),
                           Parameter('rate_factor', value=float(args.rate_factor)),
                           Parameter('start_delay', value=start_delay),
                           Parameter('wait_for_subscribers', value=4),
                           Parameter('initial_kvsa', value=float(args.kvsa))],
        'controller': common + [Parameter('kvsa_reference', value=float(args.kvsa))],
        'svf': common,
        'estimator': common,
        'recorder': common + [Parameter('output', value=str(args.record))],
        'bridge': common + [Parameter('port', value=str(args.port or '')),
                            Parameter('baud', value=int(args.baud))],
        'view': [Parameter('port', value=int(getattr(args, 'view_port', 8765)))],
    }


def _spin_until_done(ex, monitor, args) -> None:
    """Spin until ``args.duration`` s of estimates (their stamps: the plant's simulated time
    or the host clock, counted from the first), printing Kw once a simulated second."""
    from vss_ros.estimator import N_STATES, State, Z95
    t_start = time.monotonic()
    next_print = 1.0
    deadline = t_start + args.duration / args.rate_factor * 3.0 + 30.0
    while time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.01)
        e = monitor.est
        # stamps are the plant's simulated time or the host clock (bridge): count from
        # the first estimate
        t_sim = e[-1][0] - e[0][0] if e else 0.0
        if t_sim >= next_print:
            kw, var = e[-1][1 + State.KW], e[-1][1 + N_STATES + State.KW]
            # the truth at that sample (a wall changed live shows here), else the set one
            truth = monitor.truth.get(round(e[-1][0], 6), (args.wall_stiffness,))[0]
            print(f'  t = {t_sim:5.1f} s   Kw = {kw:8.1f} +- {Z95 * np.sqrt(var):6.1f} N/m '
                  f'(truth {truth:g})', flush=True)
            next_print += 1.0
        if t_sim >= args.duration:
            break


def _stop_processes(procs) -> None:
    for p in procs:
        p.terminate()
    for p in procs:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()


def _print_bridge(st) -> None:
    print(f'bridge: {st.samples} samples, {st.lost} lost on the link, '
          f'{st.device_skipped} skipped by the device, {st.bad_frames} bad '
          f'frames, {st.watchdog_trips} watchdog trips ({st.host_stalls} after this '
          'host stalled)')


def run_graph(args) -> int:
    localhost_env()
    import rclpy

    from vss_ros.bag import read_recording
    from vss_ros.estimator import State
    from vss_ros.nodes.common import make_executor
    from vss_ros.nodes.controller_node import ControllerNode
    from vss_ros.nodes.estimator_node import EstimatorNode
    from vss_ros.nodes.recorder_node import RecorderNode
    from vss_ros.nodes.svf_node import SvfNode
    from vss_ros.replay import replay
    from vss_ros.rig import load_rig
    from vss_ros_sim.plant_sim_node import PlantSimNode

    rig = load_rig(args.rig)
    rig_file = str(Path(args.rig).resolve())
    if args.record is None:
        args.record = str(Path(tempfile.mkdtemp(prefix='vss_graph_')) / 'live')
    if Path(args.record).exists():
        print(f'vss graph: error: {args.record} exists already; choose another --record',
              file=sys.stderr)
        return 2
    device = None
    args.device = getattr(args, 'device', 'plant')
    args.port = getattr(args, 'port', None)
    args.baud = getattr(args, 'baud', 115200)
    if args.device == 'emulator':
        args.port, device = _start_emulator(args)
    elif args.device != 'plant':
        args.port = args.device
    params = _node_params(args, rig_file)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    procs: list[subprocess.Popen] = []
    nodes = []
    bridge = None
    try:
        monitor_node = rclpy.create_node('graph_monitor', namespace='/vsa', context=ctx)
        monitor = Monitor(monitor_node)
        recorder = RecorderNode(context=ctx, parameter_overrides=params['recorder'])
        nodes = [monitor_node, recorder]
        source = 'plant' if args.port is None else 'bridge'
        view = bool(getattr(args, 'view', False))
        view_port = params['view'][0].value
        if args.processes:
            procs = _start_processes(params, source, view)
        else:
            # the pipeline first: its nodes load their compiled kernels as they are made,
            # holding the interpreter; made after the bridge, that stalls the bridge's
            # thread while it homes the device, whose watchdog then trips
            nodes += [ControllerNode(context=ctx, parameter_overrides=params['controller']),
                      SvfNode(context=ctx, parameter_overrides=params['svf']),
                      EstimatorNode(context=ctx, parameter_overrides=params['estimator'])]
            if view:
                from vss_ros.nodes.view_node import ViewNode
                nodes.append(ViewNode(context=ctx, parameter_overrides=params['view']))
                view_port = nodes[-1].port       # the one it took for port 0
        # as spin_node does: the start-up heap (numba, llvm, rclpy) out of the collector's
        # way; a full collection of it stalls the composed graph, bridge thread included
        gc.collect()
        gc.freeze()
        if not args.processes:        # then the source: the bridge talks to the device at once
            if source == 'bridge':
                from vss_ros.nodes.bridge_node import BridgeNode
                bridge = BridgeNode(context=ctx, parameter_overrides=params['bridge'])
                nodes.append(bridge)
            else:
                nodes.append(PlantSimNode(context=ctx, parameter_overrides=params['plant']))
        ex = make_executor(ctx)
        for n in nodes:
            ex.add_node(n)
        recorder.discover_until(ex, 3.0 if args.processes else 1.0)
        mode = 'separate processes' if args.processes else 'one composed process'
        src = 'plant_sim' if source == 'plant' else f'bridge ({args.port})'
        if view:
            print(f'live view: open ws://127.0.0.1:{view_port} in Foxglove '
                  '(layout: config/foxglove_layout.json)')
        print(f'vss graph: {src}, controller, svf, estimator, recorder in {mode} '
              f'(ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}, discovery LOCALHOST); '
              f'{args.duration:g} s simulated at {args.rate_factor:g}x real time; '
              f'wall {args.wall_stiffness:g} N/m, Kvsa {args.kvsa:g} Nm/rad')
        _spin_until_done(ex, monitor, args)
        for n in nodes:
            if n is not recorder:
                ex.remove_node(n)
            if isinstance(n, EstimatorNode):    # composed: its final counts, not the last
                monitor.inputs.update(          # diagnostics' (up to a second old)
                    {k: v for k, v in n.stats.items() if k in monitor.losses})
        bag = recorder.close()
    finally:
        _stop_processes(procs)
        if bridge is not None:
            _print_bridge(bridge.session.stats)
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)
        if device is not None:      # after the bridge, which stops the motors first
            device.terminate()
            device.wait(timeout=10)
    return _summary(args, rig, monitor, bag, read_recording, replay, State.KW)


def _summary(args, rig, monitor, bag, read_recording, replay, ikw) -> int:
    e = monitor.arrays()
    if e.shape[0] == 0:
        print('vss graph: error: no estimates were published', file=sys.stderr)
        return 1
    t, kw = e[:, 0], e[:, 1 + ikw]
    truth_kw = args.wall_stiffness
    contact_t = [tt for tt, (_kw, _dw, c) in sorted(monitor.truth.items()) if c > 0.5]
    t_contact = contact_t[0] if contact_t else None
    outside = np.flatnonzero(np.abs(kw - truth_kw) > 0.02 * truth_kw)
    t_conv = (t[outside[-1]] if outside.size else t[0]) - (t_contact or t[0])
    since = (f'after first contact at {t_contact - t[0]:.2f} s' if t_contact is not None
             else 'after the first estimate (no ground truth from a device)')
    print(f'live: {e.shape[0]} estimates; final Kw = {kw[-1]:.1f} N/m '
          f'(truth {truth_kw:g}, error {100 * (kw[-1] - truth_kw) / truth_kw:+.2f} %), within 2 % '
          f'{t_conv:.2f} s {since}')
    data = read_recording(bag, rig)
    # replay from the sample the live estimator started at (in --processes mode a node may
    # come up after the first samples were recorded)
    k0 = int(np.searchsorted(data.t, t[0] - 0.5 * rig.ts))
    # on the live estimator's grid: with host-clock stamps (bridge) the bag's grid, anchored
    # at its own first stamp, lies a fraction of a sample off, and the command acting over
    # a sample can then be the neighbouring one
    first = int(round((data.t[k0] - t[0]) * rig.sample_rate))   # > 0: the bag began later
    data.t = t[0] + rig.ts * (first + np.arange(data.t.shape[0] - k0))
    data.y = data.y[k0:]
    res = replay(data, rig)
    slots = np.rint((t - data.t[0]) * rig.sample_rate).astype(int)
    ok = (slots >= 0) & (slots < res.t.shape[0])
    diff = np.abs(res.kw[slots[ok]] - kw[ok])
    print(f'recorded {bag}: {data.t.shape[0]} samples, {data.missing} missing; offline replay '
          f'of the bag matches the live Kw within {diff.max():.3g} N/m (max over '
          f'{ok.sum()} samples; {diff[-1]:.3g} N/m at the end)')
    if diff.max() > 1e-6:
        seen = ', '.join(f'{monitor.inputs.get(k, 0)} {what}'
                         for k, what in monitor.losses.items())
        print(f'  (the estimator and the recording did not see the same inputs: the bag began '
              f'{max(first, 0)} samples after the first estimate and misses {data.missing}; '
              f'the estimator counted {seen}; the estimate then differs while it converges)')
    return 0


def _start_emulator(args) -> tuple[str, subprocess.Popen]:
    """``vss device`` in a process of its own; returns (its port's link, the process)."""
    from vss_ros_sim.device import spawn
    link = Path(tempfile.mkdtemp(prefix='vss_device_')) / 'device'
    extra = ['--wall-stiffness', str(args.wall_stiffness), '--wall-damping',
             str(args.wall_damping)]
    for e in args.effect or ():
        extra += ['--effect', e]
    proc = spawn(args.rig, link, *extra)
    print(f'device emulator on {os.readlink(link)} (link {link})')
    return str(link), proc


def _start_processes(params, source: str = 'plant', view: bool = False) -> list:
    """Each node in its own process, through the console entry points' modules."""
    procs = []
    modules = {source: ('vss_ros_sim.plant_sim_node' if source == 'plant'
                        else 'vss_ros.nodes.bridge_node'),
               'controller': 'vss_ros.nodes.controller_node',
               'svf': 'vss_ros.nodes.svf_node', 'estimator': 'vss_ros.nodes.estimator_node'}
    if view:
        modules['view'] = 'vss_ros.nodes.view_node'
    env = localhost_env(dict(os.environ))
    for key, module in modules.items():
        ros_args = ['--ros-args', '-r', '__ns:=/vsa']
        for p in params[key]:
            v = p.value
            ros_args += ['-p', f'{p.name}:={v}']
        procs.append(subprocess.Popen([sys.executable, '-m', module, *ros_args], env=env))
    return procs
