"""Live-graph performance: samples dropped, CPU per node, latency joint_states -> estimate.

Run: ``python benchmarks/graph_latency.py [--duration 60] [--rates 200 400 1000]
[--modes processes composed]``. ``processes``: each node in its own process (the entry
points ``ros2 run`` uses); ``composed``: plant_sim, controller, svf and estimator in one
process (``ros2 run vss_ros composed``). DDS on loopback; a monitor in this process
timestamps the arrival of every joint_states and estimate message, so the latency is the
whole path plant -> estimator -> estimate as a subscriber sees it. CPU per process is read
from /proc (user + system time over the run). ``--source emulator`` replaces plant_sim by
the bridge node and the device emulator (``vss device``) over a pty; ``--view on|both`` adds
the Foxglove ``view`` node (its own process) and a protocol client subscribed to everything it
serves (``both``: each run without and with it). The table at the end
puts the numbers beside those of the graph before its hot path was lightened (then: the SVF
topic waited for, rclpy message objects on every hop).
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time

import numpy as np

from vss_ros.apps.graph import localhost_env
from vss_ros.nodes.common import PIPELINE_QOS

WARMUP = 5.0   # [s] excluded from the steady-state latency
NODES = {'plant_sim': 'vss_ros_sim.plant_sim_node', 'controller': 'vss_ros.nodes.controller_node',
         'svf': 'vss_ros.nodes.svf_node', 'estimator': 'vss_ros.nodes.estimator_node'}


def cpu_seconds(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def write_rig(rate: float, tmp: Path) -> Path:
    """The bundled rig at another sample rate, as a rig file."""
    from vss_ros.rig import load_rig
    from vss_ros.rig import write_rig as write
    return write(load_rig().replace(sample_rate=rate, name=f'vsaut2_{rate:g}hz'),
                 tmp / 'rig.yaml')


def start_emulator(rig_file: Path, tmp: Path) -> tuple[subprocess.Popen, Path]:
    """``vss device`` in its own process; returns it and its port's link."""
    from vss_ros_sim.device import spawn
    return spawn(rig_file, tmp / 'device'), tmp / 'device'


# the graph before its hot path was lightened (processes, 45 s): produced, without estimate,
# CPU plant / controller / svf / estimator, latency p50 / p99 [ms]
BEFORE = {200: ('100 %', '0', '22 / 13 / 11 / 26 %', '1.72 / 3.53'),
          400: ('100 %', '0', '39 / 25 / 22 / 49 %', '1.26 / 195'),
          1000: ('99 %', '27220 of 44416', '43 / 39 / 35 / 50 %', '189 / 237')}


def run(rate: float, duration: float, source: str = 'plant', mode: str = 'processes',
        echo=print, view: bool = False) -> dict:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    tmp = Path(tempfile.mkdtemp())
    rig_file = write_rig(rate, tmp)
    env = localhost_env(dict(os.environ))
    procs = {}
    nodes = dict(NODES)
    device = link = None
    if source == 'emulator':
        device, link = start_emulator(rig_file, tmp)
        del nodes['plant_sim']
        nodes = {'bridge': 'vss_ros.nodes.bridge_node', **nodes}
    # the source node's own parameters, as a parameter file section (read by its process,
    # or by the composed one)
    src = 'bridge' if source == 'emulator' else 'plant_sim'
    own = ({'port': link, 'baud': 460800 if rate > 400 else 115200} if device
           else {'start_delay': 3.0})
    params = tmp / 'source.yaml'
    params.write_text(f'/vsa/{src}:\n  ros__parameters:\n'
                      + ''.join(f'    {k}: {v}\n' for k, v in own.items()))
    if mode == 'composed':
        nodes = {'composed': 'vss_ros.apps.composed'}
    # the bridge last: it sends samples as soon as the device is homed, and a controller
    # still loading its kernels then trips the device watchdog (a re-homing in the numbers)
    for name, module in sorted(nodes.items(), key=lambda item: item[0] == 'bridge'):
        if name == 'bridge':
            time.sleep(4.0)
        args = [sys.executable, '-m', module]
        if mode == 'composed':
            args += ['--source', 'bridge' if source == 'emulator' else 'plant']
        args += ['--ros-args', '-r', '__ns:=/vsa', '-p', f'rig_file:={rig_file}']
        if name in (src, 'composed'):
            args += ['--params-file', str(params)]
        procs[name] = subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL,
                                       stderr=open(tmp / f'{name}.log', 'w'))
    client = None
    if view:
        # the view node in its own process, a Foxglove client subscribed to all it serves
        from vss_ros.apps.view_client import ViewClient
        port = 18765 + int(rate) % 1000
        procs['view'] = subprocess.Popen(
            [sys.executable, '-m', 'vss_ros.nodes.view_node', '--ros-args', '-r', '__ns:=/vsa',
             '-p', f'port:={port}'], env=env, stdout=subprocess.DEVNULL,
            stderr=open(tmp / 'view.log', 'w'))
        end = time.monotonic() + 60.0
        while f':{port}' not in (tmp / 'view.log').read_text() and time.monotonic() < end:
            time.sleep(0.1)
        client = ViewClient(f'ws://127.0.0.1:{port}')
    os.environ.update(env)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('latency_monitor', context=ctx)
    arrivals_js: dict[int, float] = {}
    arrivals_est: dict[int, float] = {}

    first: list[float] = []

    def key(msg):
        # slots counted from the first stamp: host-clock stamps (bridge) have any phase
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        if not first:
            first.append(t)
        return round((t - first[0]) * rate)
    node.create_subscription(JointState, '/vsa/joint_states',
                             lambda m: arrivals_js.setdefault(key(m), time.perf_counter()),
                             PIPELINE_QOS)
    node.create_subscription(JointState, '/vsa/estimate',
                             lambda m: arrivals_est.setdefault(key(m), time.perf_counter()),
                             PIPELINE_QOS)
    from diagnostic_msgs.msg import DiagnosticArray
    bridge_diag: dict[str, str] = {}

    def on_diag(msg):
        for st in msg.status:
            if st.name.endswith('bridge: link'):
                bridge_diag.update({kv.key: kv.value for kv in st.values})
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 50)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        end = time.monotonic() + 20.0
        while not arrivals_js and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        cpu0 = {n: cpu_seconds(p.pid) for n, p in procs.items()}
        cpu0_dev = cpu_seconds(device.pid) if device is not None else 0.0
        t0 = time.monotonic()
        while time.monotonic() - t0 < duration:
            ex.spin_once(timeout_sec=0.01)
        cpu1 = {n: cpu_seconds(p.pid) for n, p in procs.items()}
        wall = time.monotonic() - t0
        if device is not None:
            cpu1['device emulator'] = cpu_seconds(device.pid)
            cpu0['device emulator'] = cpu0_dev
        served = ({t: len(m) for t, m in client.messages.items()} if client is not None
                  else {})
    finally:
        if client is not None:
            client.close()
        if device is not None:
            procs['device'] = device
        for p in procs.values():
            p.terminate()
        for p in procs.values():
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    ks = sorted(arrivals_js)
    if not ks:
        logs = ''.join((tmp / f'{n}.log').read_text()[-400:] for n in nodes)
        raise RuntimeError(f'no joint_states received; node logs:\n{logs}')
    expected = ks[-1] - ks[0] + 1
    produced = len(ks)
    lat = np.array([arrivals_est[k] - arrivals_js[k] for k in ks if k in arrivals_est])
    # the first seconds include the processes' start (numba loading its cache, a queue of
    # samples to catch up on): the steady state is measured after WARMUP s
    k_warm = ks[0] + int(WARMUP * rate)
    lat_warm = np.array([arrivals_est[k] - arrivals_js[k] for k in ks
                         if k in arrivals_est and k >= k_warm])
    # samples published before the estimator process had subscribed are start-up, not loss
    k_first = min(arrivals_est) if arrivals_est else ks[-1]
    missing_est = sum(k not in arrivals_est for k in ks[:-10] if k >= k_first)
    before = sum(k < k_first for k in ks)
    sim_rate = produced / wall
    if view:
        mode += ' + view'
    echo(f'{rate:6.0f} Hz for {wall:.0f} s ({source}, {mode}): {produced} samples produced '
         f'({sim_rate:.0f}/s, {100 * sim_rate / rate:.0f} % of real time), '
         f'{expected - produced} stamps skipped, {missing_est} samples without an estimate '
         f'(after {before} samples published before the first estimate)')
    if bridge_diag:
        echo(f'        bridge: {bridge_diag.get("samples")} samples received from the device, '
             f'{bridge_diag.get("lost")} lost on the link, {bridge_diag.get("device_skipped")} '
             f'periods the device skipped, {bridge_diag.get("published")} '
             f'published, {bridge_diag.get("bad_frames")} bad frames')
    if view:
        echo(f'        view: {served.get("/vsa/estimate", 0)} estimates and '
             f'{served.get("/vsa/joint_states", 0)} joint_states served to the client')
    order = ('plant_sim', 'bridge', 'composed', 'controller', 'svf', 'estimator', 'view',
             'device emulator')
    cpu = {n: 100 * (cpu1[n] - cpu0[n]) / wall for n in sorted(cpu1, key=order.index)}
    echo('        CPU per process: ' + ', '.join(f'{n} {c:.0f} %' for n, c in cpu.items()))
    row = {'rate': rate, 'mode': mode, 'produced': f'{100 * sim_rate / rate:.0f} %',
           'missing': f'{missing_est} of {len(ks)}', 'cpu': ' / '.join(f'{c:.0f}' for c in
                                                                      cpu.values()) + ' %',
           'latency': 'no estimates'}
    if lat_warm.size:
        p50, p99, mx = (1e3 * np.percentile(lat_warm, 50), 1e3 * np.percentile(lat_warm, 99),
                        1e3 * lat_warm.max())
        echo(f'        latency joint_states -> estimate after {WARMUP:g} s: p50 {p50:.2f} ms, '
             f'p99 {p99:.2f} ms, max {mx:.2f} ms (whole run: p99 '
             f'{1e3 * np.percentile(lat, 99):.2f} ms, max {1e3 * lat.max():.2f} ms)')
        row['latency'] = f'{p50:.2f} / {p99:.2f} / {mx:.1f}'
    return row


def table(rows: list[dict], source: str, echo=print) -> tuple[list[str], list[list[str]]]:
    """The rows as a markdown table, beside the graph's before its hot path was lightened;
    returns its columns and cells, ``echo`` given each line."""
    columns = ['rate', 'mode', 'produced', 'without estimate', 'CPU per process',
               'latency p50 / p99 / max [ms]', 'before: without estimate, p50 / p99']
    echo('')
    echo('| ' + ' | '.join(columns) + ' |')
    echo('|' + '---|' * len(columns))
    cells = []
    for r in rows:
        before = BEFORE.get(int(r['rate'])) if source == 'plant' else None
        was = f'{before[1]}, {before[3]}' if before and r['mode'] == 'processes' else ''
        cells.append([f"{r['rate']:g} Hz", r['mode'], r['produced'], r['missing'], r['cpu'],
                      r['latency'], was])
        echo('| ' + ' | '.join(cells[-1]) + ' |')
    return columns, cells


def arguments() -> argparse.ArgumentParser:
    """The command line's options."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--duration', type=float, default=60.0)
    ap.add_argument('--rates', type=float, nargs='+', default=[200.0, 400.0, 1000.0])
    ap.add_argument('--modes', nargs='+', choices=('processes', 'composed'),
                    default=['processes', 'composed'])
    ap.add_argument('--source', choices=('plant', 'emulator'), default='plant',
                    help='plant_sim, or the bridge + device emulator over a pty')
    ap.add_argument('--view', choices=('off', 'on', 'both'), default='off',
                    help='the Foxglove view node (its own process) with a client subscribed '
                         'to all it serves: off, on, or each run both ways')
    return ap


def tabulate(args: argparse.Namespace, echo=print) -> list[tuple]:
    """The table: [(columns, rows, notes)], the notes each run's lines (what ``run`` prints:
    samples, CPU per process by name, latency); ``echo`` is given each printed line."""
    notes = []

    def keep(line: str) -> None:
        notes.append(line.strip())
        echo(line)
    views = {'off': (False,), 'on': (True,), 'both': (False, True)}[getattr(args, 'view',
                                                                             'off')]
    rows = [run(rate, args.duration, args.source, mode, keep, view)
            for rate in args.rates for mode in args.modes for view in views]
    columns, cells = table(rows, args.source, echo)
    return [(columns, cells, notes)]


def main() -> None:
    tabulate(arguments().parse_args())


if __name__ == '__main__':
    main()
