"""The live view: the ``view`` node's Foxglove WebSocket server, read by a protocol client.

The graph is ``composed --source bridge`` (the lifecycle bridge composed with the
controller, svf and estimator) against the device emulator (``vss device``) over a pty;
the view node runs in its own process as ``ros2 run`` starts it. The client
(``vss_ros.apps.view_client``) speaks the Foxglove WebSocket protocol; what it receives is
compared with what a plain ROS subscriber gets on /vsa/estimate.
"""
import math
import os
from pathlib import Path
import re
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from rclpy.serialization import deserialize_message

from vss_ros.apps.graph import localhost_env
from vss_ros.apps.view_client import ViewClient
from vss_ros.estimator import State, Z95
from vss_ros.rig import DEFAULT_RIG


def graph(test):
    """A test on the live graph (DDS, the emulator, several processes)."""
    return pytest.mark.ros(pytest.mark.device(pytest.mark.slow(test)))

ROOT = Path(__file__).resolve().parent.parent


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _other_address() -> str | None:
    """An address of this machine that is not loopback, if it has one."""
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.connect(('192.0.2.1', 9))        # TEST-NET-1: nothing is sent
            addr = s.getsockname()[0]
    except OSError:
        return None
    return None if addr.startswith('127.') else addr


def _same(a: float, b: float, rel: float = 0.0) -> bool:
    """Equal (within ``rel``), or both NaN (a state not estimated yet)."""
    return (math.isnan(a) and math.isnan(b)) or abs(a - b) <= rel * abs(b)


def _stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


@pytest.fixture
def live_graph(tmp_path):
    """emulator -> composed (bridge, controller, svf, estimator) -> view; yields the view's
    url. Every process with loopback discovery and this run's domain."""
    from vss_ros_sim.device import spawn
    env = localhost_env(dict(os.environ))
    os.environ.update(env)
    procs = [spawn(DEFAULT_RIG, tmp_path / 'device')]
    port = _free_port()
    ros = ['--ros-args', '-r', '__ns:=/vsa']
    logs = {name: tmp_path / f'{name}.log' for name in ('composed', 'view')}
    procs.append(subprocess.Popen(
        [sys.executable, '-m', 'vss_ros.apps.composed', '--source', 'bridge', *ros,
         '-p', f'port:={tmp_path / "device"}'], env=env, cwd=ROOT,
        stdout=subprocess.DEVNULL, stderr=open(logs['composed'], 'w')))
    procs.append(subprocess.Popen(
        [sys.executable, '-m', 'vss_ros.nodes.view_node', *ros, '-p', f'port:={port}'],
        env=env, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=open(logs['view'], 'w')))
    url = f'ws://127.0.0.1:{port}'
    end = time.monotonic() + 60.0
    while time.monotonic() < end and url not in logs['view'].read_text():
        assert procs[-1].poll() is None, logs['view'].read_text()
        time.sleep(0.1)
    assert url in logs['view'].read_text(), logs['view'].read_text()
    try:
        yield url, port, logs, procs
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()


@graph
def test_view_serves_the_estimates_as_on_the_topic(live_graph):
    import rclpy
    from sensor_msgs.msg import JointState

    from vss_ros.nodes.common import make_executor, PIPELINE_QOS
    url, port, logs, procs = live_graph
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('view_probe', context=ctx)
    on_topic = {}
    node.create_subscription(JointState, '/vsa/estimate',
                             lambda m: on_topic.__setitem__(_stamp(m), m), PIPELINE_QOS)
    ex = make_executor(ctx)
    ex.add_node(node)
    client = ViewClient(url)
    try:
        end = time.monotonic() + 90.0
        while time.monotonic() < end and (len(client.messages.get('/vsa/estimate', ())) < 400
                                          or len(on_topic) < 400):
            ex.spin_once(timeout_sec=0.02)
            assert client.error is None, client.error
        for _ in range(50):                          # the last ones in on both sides
            ex.spin_once(timeout_sec=0.01)
    finally:
        client.close()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    text = ''.join(p.read_text()[-1500:] for p in logs.values()) + str(
        [p.poll() for p in procs])
    assert client.subprotocol in ('foxglove.websocket.v1', 'foxglove.sdk.v1')
    ch = client.channels['/vsa/estimate']
    assert (ch['encoding'], ch['schemaName'], ch['schemaEncoding']) == (
        'cdr', 'sensor_msgs/msg/JointState', 'ros2msg')
    served = [deserialize_message(raw, JointState)
              for _t, raw in client.messages.get('/vsa/estimate', [])]
    assert len(served) >= 400, text
    common = [m for m in served if _stamp(m) in on_topic]
    assert len(common) >= 300, (len(common), len(served), len(on_topic))
    for m in common:                   # the same estimate, bit for bit
        ros = on_topic[_stamp(m)]
        assert list(m.name) == list(ros.name)
        assert np.array_equal(m.position, ros.position, equal_nan=True)   # NaN before the
        assert np.array_equal(m.effort, ros.effort, equal_nan=True)       # first contact
    # the JSON channel: Kw, Dw, the wall place with their 95 % bands, from the same messages
    import json
    banded = [json.loads(raw) for _t, raw in client.messages.get('/vsa/view/estimate', [])]
    by_stamp = {b['header']['stamp']['sec'] * 1_000_000_000 + b['header']['stamp']['nsec']: b
                for b in banded}
    matched = 0
    for stamp, ros in on_topic.items():
        b = by_stamp.get(stamp)
        if b is None:
            continue
        matched += 1
        for name, i in (('kw', State.KW), ('dw', State.DW), ('wall_rest', State.WALL_REST)):
            half = Z95 * math.sqrt(ros.effort[i])
            assert _same(b[name], ros.position[i])
            assert _same(b[f'{name}_low'], ros.position[i] - half, 1e-12)
            assert _same(b[f'{name}_high'], ros.position[i] + half, 1e-12)
        assert _same(b['r'], ros.position[State.R]) and _same(b['q2'], ros.position[State.Q2])
        assert isinstance(b['contact'], bool)
    assert matched >= 300, matched
    # the other topics, and the bridge's and the estimator's diagnostics
    assert len(client.messages.get('/vsa/joint_states', ())) > 100
    assert len(client.messages.get('/vsa/command', ())) > 100
    diags = [json.loads(raw) for _t, raw in client.messages.get('/vsa/view/diagnostics', [])]
    last = {}
    for d in diags:
        last.update(d)
    bridge = next(v for k, v in last.items() if k.endswith('bridge: link'))
    assert bridge['lifecycle'] == 'active' and bridge['state'] == 'READY', bridge
    assert any(k.endswith('estimator: inputs') for k in last), last


@graph
def test_view_listens_on_loopback_only(live_graph):
    url, port, _logs, _procs = live_graph
    other = _other_address()
    if other is None:
        pytest.skip('this machine has no address but loopback')
    with pytest.raises(OSError):
        socket.create_connection((other, port), timeout=2.0).close()
    socket.create_connection(('127.0.0.1', port), timeout=2.0).close()


@pytest.mark.ros
def test_view_port_in_use_is_one_clear_line(tmp_path):
    env = localhost_env(dict(os.environ))
    with socket.socket() as held:
        held.bind(('127.0.0.1', 0))
        held.listen()
        port = held.getsockname()[1]
        res = subprocess.run([sys.executable, '-m', 'vss_ros.nodes.view_node', '--ros-args',
                              '-r', '__ns:=/vsa', '-p', f'port:={port}'], env=env, cwd=ROOT,
                             capture_output=True, text=True, timeout=60)
    assert res.returncode != 0
    assert re.search(rf'view: cannot serve on 127.0.0.1:{port}: .*choose another port',
                     res.stderr), res.stderr
    assert 'Traceback' not in res.stderr


def test_layout_file_is_current_and_reads_recorded_topics():
    """config/foxglove_layout.json is what view_layout builds, and it plots only topics a
    recording has and the view forwards (or its own scripts derive from them)."""
    import json

    from vss_ros.apps.view_layout import BANDS, CONTACT, LAYOUT_FILE, layout_text
    from vss_ros.nodes.recorder_node import DEFAULT_TOPICS
    from vss_ros.nodes.view_node import FORWARDED
    assert LAYOUT_FILE.read_text() == layout_text(), (
        'regenerate: python -m vss_ros.apps.view_layout --write config/foxglove_layout.json')
    text = json.loads(LAYOUT_FILE.read_text())
    served = {t if t.startswith('/') else f'/vsa/{t}' for t in FORWARDED}
    paths = re.findall(r'"value": "([^".\[]+)', LAYOUT_FILE.read_text())
    assert paths
    for topic in paths:
        assert topic in (BANDS, CONTACT) or (topic in DEFAULT_TOPICS and topic in served), topic
    scripts = text['userScripts'].values()
    inputs = {m for s in scripts for m in re.findall(r'inputs = \["([^"]+)"', s['sourceCode'])}
    assert inputs and inputs <= set(DEFAULT_TOPICS) & served
