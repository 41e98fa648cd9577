"""The live graph over real DDS on loopback, a private rclpy context per test.

Each test starts the nodes it needs in one context, spins them on a background executor and
watches the topics with a helper node, with timeouts and cleanup in ``finally``.
"""
import os
from pathlib import Path
import subprocess
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from vss_ros.bag import read_recording
from vss_ros.estimator import State, STATE_NAMES
from vss_ros.estimator.layout import Cfg
from vss_ros.nodes.common import PIPELINE_QOS
from vss_ros.nodes.controller_node import ControllerNode
from vss_ros.nodes.conversions import to_sec
from vss_ros.nodes.estimator_node import EstimatorNode
from vss_ros.nodes.recorder_node import RecorderNode
from vss_ros.nodes.svf_node import SvfNode
from vss_ros.replay import replay
from vss_ros.rig import load_rig
from vss_ros.svf import group_delay
from vss_ros_sim.plant_sim_node import PlantSimNode

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parent.parent
RIG = load_rig()
RATE = 1.0  # simulated seconds per wall second (real time: robust on a loaded machine)


class Graph:
    """Nodes in a private context on a background executor, plus a watching helper node."""

    def __init__(self, *, svf=True, plant_params=(), estimator_params=(), svf_params=(),
                 recorder=None):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        plant = [Parameter('rate_factor', value=RATE), Parameter('start_delay', value=0.5),
                 *plant_params]
        self.plant = PlantSimNode(context=self.ctx, parameter_overrides=plant)
        self.controller = ControllerNode(context=self.ctx)
        self.svf = (SvfNode(context=self.ctx, parameter_overrides=list(svf_params)) if svf
                    else None)
        self.estimator = EstimatorNode(context=self.ctx,
                                       parameter_overrides=list(estimator_params))
        self.recorder = (RecorderNode(context=self.ctx, parameter_overrides=[
            Parameter('output', value=str(recorder))]) if recorder else None)
        self.helper = rclpy.create_node('helper', context=self.ctx)
        self.estimates = []
        self.diagnostics = []
        self.svf_msgs = []
        self.helper.create_subscription(JointState, '/vsa/estimate', self._on_est,
                                        PIPELINE_QOS)
        self.helper.create_subscription(JointState, '/vsa/svf', self._on_svf,
                                        PIPELINE_QOS)
        self.helper.create_subscription(DiagnosticArray, '/diagnostics',
                                        lambda m: self.diagnostics.append(m.status[0]), 10)
        self.nodes = [n for n in (self.plant, self.controller, self.svf, self.estimator,
                                  self.recorder, self.helper) if n is not None]
        self.ex = SingleThreadedExecutor(context=self.ctx)
        for n in self.nodes:
            self.ex.add_node(n)
        if self.recorder:
            self.recorder.discover_until(self.ex, 1.0)
        self.thread = threading.Thread(target=self.ex.spin, daemon=True)
        self.thread.start()

    def _on_est(self, msg):
        self.estimates.append((to_sec(msg.header.stamp), *msg.position, *msg.effort))

    def _on_svf(self, msg):
        self.svf_msgs.append((to_sec(msg.header.stamp), *msg.position))

    def wait_sim(self, t_sim, timeout=60.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self.estimates and self.estimates[-1][0] >= t_sim:
                return
            time.sleep(0.02)
        raise TimeoutError(f'no estimate for t >= {t_sim} s within {timeout} s')

    def kw(self):
        e = np.array(self.estimates)
        return e[:, 0], e[:, 1 + State.KW]

    def set(self, node, name, value):
        return node.set_parameters([Parameter(name, value=value)])[0]

    def call(self, srv_type, name, request, timeout=5.0):
        client = self.helper.create_client(srv_type, name)
        assert client.wait_for_service(timeout_sec=timeout)
        future = client.call_async(request)
        end = time.monotonic() + timeout
        while not future.done() and time.monotonic() < end:
            time.sleep(0.01)
        return future.result()

    def close(self):
        self.ex.shutdown(timeout_sec=2.0)
        self.thread.join(timeout=5.0)
        for n in self.nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


def test_graph_converges_to_kw_within_2_percent_within_5_s_of_contact():
    g = Graph()
    try:
        g.wait_sim(8.0)
        t, kw = g.kw()
    finally:
        g.close()
    outside = np.flatnonzero(np.abs(kw - 1000.0) > 20.0)
    t_contact = 0.34  # the profile reaches the wall here (checked in test_plant)
    assert t[outside[-1]] - t_contact < 5.0
    assert abs(kw[-1] - 1000.0) < 20.0


def test_live_parameters_take_effect_and_bad_values_are_refused_with_the_reason():
    g = Graph()
    try:
        g.wait_sim(4.0)
        for node, name, value, reason in (
                (g.estimator, 'alpha_k', -1.0, 'out of range'),
                (g.estimator, 'alpha_k', float('nan'), 'value: nan'),
                (g.estimator, 'belt_anticipation', 1.0, 'type'),
                (g.svf, 'wn', 0.0, 'out of range'),
                (g.controller, 'profile', 'zigzag', 'profile kind must be one of')):
            r = g.set(node, name, value)
            assert not r.successful and reason in r.reason, (name, r.reason)
        _, kw = g.kw()
        before = kw[-1]
        assert abs(before - 1000.0) < 25.0
        # belt anticipation off: Kw comes out a factor (Kvsa + Kb) / Kb too high
        assert g.set(g.estimator, 'belt_anticipation', False).successful
        assert g.set(g.estimator, 'kw_noise', 200.0).successful
        t_switch = g.estimates[-1][0]
        g.wait_sim(t_switch + 4.0)
        t, kw = g.kw()
        factor = (400.0 + RIG.belt_stiffness) / RIG.belt_stiffness
        assert kw[-1] / 1000.0 == pytest.approx(factor, rel=0.05)
        # Wn live: a wider SVF passes more quantisation noise into r_dot
        s = np.array(g.svf_msgs)
        rd_before = np.std(np.diff(s[-200:, 2]))
        assert g.set(g.svf, 'wn', 400.0).successful
        n0 = len(g.svf_msgs)
        g.wait_sim(g.estimates[-1][0] + 1.5)
        s = np.array(g.svf_msgs[n0 + 20:])
        assert np.std(np.diff(s[:, 2])) > 2.0 * rd_before
        assert g.svf.filter.wn == 400.0
        # the estimator's own SVF (svf_source internal) is tuned on the estimator
        assert not g.set(g.estimator, 'wn', -5.0).successful
        assert g.set(g.estimator, 'wn', 150.0).successful
        assert g.estimator.grid.filter.wn == 150.0
        # and the nodes kept running
        n = len(g.estimates)
        time.sleep(0.3)
        assert len(g.estimates) > n
    finally:
        g.close()


def test_reset_restarts_the_estimate():
    g = Graph()
    try:
        g.wait_sim(4.0)
        assert abs(g.kw()[1][-1] - 1000.0) < 30.0
        n = len(g.estimates)
        resp = g.call(Trigger, '/vsa/estimator/reset', Trigger.Request())
        assert resp.success
        g.wait_sim(g.estimates[-1][0] + 3.0)
        kw_after = np.array(g.estimates[n:])[:, 1 + State.KW]
        assert np.min(np.abs(kw_after)) < 50.0       # started again from Kw = 0
        assert abs(kw_after[-1] - 1000.0) < 30.0     # and re-converged
    finally:
        g.close()


def test_dropped_joint_states_give_predict_only_and_a_warning():
    g = Graph(plant_params=[Parameter('drop_rate', value=0.1)])
    try:
        g.wait_sim(5.0)
        time.sleep(1.2)
    finally:
        g.close()
    st = g.estimator.stats
    assert st['missing_joint_states'] > 20
    assert any(d.level == DiagnosticStatus.WARN and 'predicted only' in d.message
               for d in g.diagnostics)
    assert abs(g.kw()[1][-1] - 1000.0) < 30.0


def test_without_an_svf_node_the_internal_svf_estimates_in_full():
    g = Graph(svf=False)
    try:
        g.wait_sim(4.0)
    finally:
        g.close()
    st = g.estimator.stats
    assert st['missing_svf'] == 0 and st['processed'] > 500
    assert abs(g.kw()[1][-1] - 1000.0) < 20.0


def test_with_the_svf_topic_the_estimator_takes_the_svf_nodes_filter_and_follows_it():
    # the svf node started at Wn 150 rad/s, retuned live to 250: the estimator's detectors
    # allow for that filter's delay, not for the default one's
    g = Graph(svf_params=[Parameter('wn', value=150.0)],
              estimator_params=[Parameter('svf_source', value='topic')])

    def followed(wn, timeout=10.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end and g.estimator.svf_config.wn != wn:
            time.sleep(0.05)
        return g.estimator.svf_config.wn
    try:
        assert followed(150.0) == 150.0
        assert g.estimator.est.cfg[Cfg.SVF_DELAY] == pytest.approx(group_delay(150.0, 0.9))
        assert g.set(g.svf, 'wn', 250.0).successful
        assert followed(250.0) == 250.0
        assert g.estimator.est.cfg[Cfg.SVF_DELAY] == pytest.approx(group_delay(250.0, 0.9))
        assert not g.set(g.svf, 'wn', -1.0).successful      # refused there: nothing to follow
        g.wait_sim(5.0)
        time.sleep(1.2)
        assert g.estimator.svf_config.wn == 250.0
        assert abs(g.kw()[1][-1] - 1000.0) < 30.0
        values = {v.key: v.value for v in g.diagnostics[-1].values}
        assert values['svf_wn'] == '250' and values['svf_parameters'] == 'from /vsa/svf'
    finally:
        g.close()


def test_missing_svf_warns_and_stale_inputs_are_an_error():
    g = Graph(svf=False, estimator_params=[Parameter('stale_timeout', value=0.3),
                                           Parameter('svf_source', value='topic')])
    try:
        g.wait_sim(2.0)
        time.sleep(1.2)
        assert g.estimator.stats['missing_svf'] > 100
        assert any(d.level == DiagnosticStatus.ERROR and 'svf' in d.message
                   for d in g.diagnostics)
        # the EKF without SVF input still estimates
        assert abs(g.kw()[1][-1] - 1000.0) < 40.0
        g.ex.remove_node(g.plant)  # the plant falls silent
        g.diagnostics.clear()
        time.sleep(2.5)
        assert any(d.level == DiagnosticStatus.ERROR and 'joint_states' in d.message
                   for d in g.diagnostics)
    finally:
        g.close()


def test_recorded_bag_reads_back_and_replays_to_the_live_estimates(tmp_path):
    bag = tmp_path / 'live'
    g = Graph(recorder=bag)
    try:
        g.wait_sim(5.0)
    finally:
        g.close()
    from rosbags.highlevel import AnyReader
    with AnyReader([bag]) as reader:
        topics = {c.topic for c in reader.connections}
    assert {'/vsa/joint_states', '/vsa/command', '/vsa/svf', '/vsa/estimate'} <= topics
    data = read_recording(bag, RIG)
    res = replay(data, RIG)
    t, kw = g.kw()
    slots = np.rint((t - data.t[0]) * RIG.sample_rate).astype(int)
    ok = (slots >= 0) & (slots < len(res.t))
    assert ok.sum() > 500
    # same kernels, same inputs: equal up to the samples the recorder may have missed
    assert np.median(np.abs(res.kw[slots[ok]] - kw[ok])) < 1e-6
    assert abs(res.kw[-1] - kw[-1]) < 2.0


def test_vss_param_sets_gets_and_reports_refusals():
    g = Graph()
    env = dict(os.environ, PYTHONPATH=str(ROOT))

    def vss(*args):
        # a fresh process discovers the in-process graph within seconds; more on a loaded
        # machine (the refusal of a node that is not there has its own short timeout)
        wait = [] if '--timeout' in args else ['--timeout', '20']
        return subprocess.run([sys.executable, '-m', 'vss_ros.apps.cli', 'param', *args,
                               *wait], capture_output=True, text=True, env=env, timeout=90)
    try:
        p = vss('set', '/vsa/estimator', 'alpha_k', '250.0')
        assert p.returncode == 0, p.stderr
        assert g.estimator.get_parameter('alpha_k').value == 250.0
        p = vss('get', '/vsa/estimator', 'alpha_k')
        assert p.stdout.strip() == '250.0'
        p = vss('set', '/vsa/estimator', 'alpha_d', '-3.0')
        assert p.returncode == 1 and 'out of range' in p.stderr
        p = vss('list', '/vsa/svf')
        assert 'wn' in p.stdout.split()
        p = vss('get', '/vsa/nobody', 'x', '--timeout', '1')
        assert p.returncode == 2 and 'did not answer' in p.stderr
    finally:
        g.close()


def test_wall_changed_with_vss_param_set_is_tracked_live():
    # as a user would: the plant's wall goes from 200 to 1000 N/m while in contact
    g = Graph(plant_params=[Parameter('wall_stiffness', value=200.0)])
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    try:
        g.wait_sim(8.0)
        t_before = g.estimates[-1][0]           # the change comes between these two
        p = subprocess.run([sys.executable, '-m', 'vss_ros.apps.cli', 'param', 'set',
                            '/vsa/plant_sim', 'wall_stiffness', '1000.0', '--timeout', '20'],
                           capture_output=True, text=True, env=env, timeout=90)
        assert p.returncode == 0, p.stderr
        t_change = g.estimates[-1][0]
        t, kw = g.kw()
        before = kw[(t > t_before - 1.5) & (t < t_before)]
        assert np.all(np.abs(before - 200.0) < 10.0)           # the soft wall, learnt
        g.wait_sim(t_change + 3.5)
        e = np.array(g.estimates)
        t, kw, sd = e[:, 0], e[:, 1 + State.KW], np.sqrt(e[:, 1 + len(STATE_NAMES) + State.KW])
        win = (t > t_change + 2.5) & (t < t_change + 3.5)
        late = kw[win]
        # 10 bit: within 2 % in 2 s is not reached (README). 2.5-3.5 s after: offline over
        # 40 phases of the sine at most 3.2 %, over nine motions 2.9 %, once live 4.3 %
        # (a stiff wall at 10 bit moves the output over 8 LSB: Kw 939 +- 39 right after the
        # re-run, then learnt slowly); within 6 %, and the interval says how far
        assert late.size > 100 and np.all(np.abs(late - 1000.0) < 60.0), late[::20]
        assert np.mean(np.abs(late - 1000.0) <= 1.96 * sd[win]) > 0.9
        # the count comes with the 1 Hz diagnostics
        end = time.monotonic() + 5.0
        changes = 0
        while changes < 1 and time.monotonic() < end:
            diag = [s for s in g.diagnostics if s.name.endswith('estimator: inputs')]
            changes = max((int(kv.value) for s in diag for kv in s.values
                           if kv.key == 'wall_changes'), default=0)
            time.sleep(0.1)
        assert changes >= 1, (f'estimator counted {g.estimator.est.wall_changes} changes '
                              f'({g.estimator.stats}); diagnostics said {changes}')
    finally:
        g.close()


def test_a_parameter_file_may_hold_every_parameter_the_estimator_node_declares():
    """``settings.load_values`` refuses unknown keys in the estimator's section but the
    node's own (``NODE_ONLY``): those must be exactly what the node declares beside the
    estimator settings and the rig."""
    from vss_ros.settings import BY_NAME, NODE_ONLY
    g = Graph()
    try:
        names = set(g.estimator._parameters)
    finally:
        g.close()
    own = {n for n in names if n not in BY_NAME and not n.startswith('rig.')}
    assert own <= set(NODE_ONLY), own - set(NODE_ONLY)
