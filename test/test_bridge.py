"""The bridge node against a device over real pseudo-terminals, through a fault proxy.

One suite parametrised by device (``DEVICES``): the Python emulator (vss_ros_sim.device)
and the firmware of firmware/ built for the atmega2560 and run in simavr. Real DDS on
loopback, a private rclpy context per test.
"""
import gc
import math
import os
from pathlib import Path
import re
import subprocess
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
import serial

from vss_ros.link import LinkConfig, State
from vss_ros.link_limits import WATCHDOG_MS_HOST_MAX, WATCHDOG_MS_MIN
from vss_ros.nodes.bridge_node import BridgeNode
from vss_ros.nodes.common import PIPELINE_QOS
from vss_ros.nodes.controller_node import ControllerNode
from vss_ros.nodes.conversions import joint_state, to_sec
from vss_ros.protocol import Status
from vss_ros.rig import load_rig
from vss_ros_sim.device import DeviceCore, DeviceOptions, ForeignDevice, PtyDevice
from vss_ros_sim.link_proxy import Faults, LinkProxy

pytestmark = [pytest.mark.ros, pytest.mark.device]
RIG = load_rig()
DEVICES = ['emulator', 'firmware']
ROOT = Path(__file__).resolve().parent.parent


class EmulatorDevice:
    """The Python emulator on a pty behind a stable symlink."""

    def __init__(self, path, options=None):
        self.link, self.options = path, options or DeviceOptions()
        self.plug()

    def plug(self):
        self.core = DeviceCore(RIG, options=self.options)
        self.pty = PtyDevice(self.core, self.link).start()

    def unplug(self):
        self.pty.close()

    def restart(self, pause=0.5):
        self.unplug()
        time.sleep(pause)
        self.plug()

    def close(self):
        self.pty.close()


class FirmwareDevice:
    """The firmware's ELF in simavr (firmware/sim/vss_sim), its UART on a pty."""

    def __init__(self, path, options=None):
        self.link, self.core = path, None
        self.glitches = (options or DeviceOptions()).off_centre_homings
        self.log = Path(str(path) + '.log')
        self.proc = None
        self.plug()

    def plug(self):
        self.proc = subprocess.Popen(
            [str(ROOT / 'firmware/sim/vss_sim'), str(ROOT / FIRMWARE_ELF), '--link',
             str(self.link), '--index-glitches', str(self.glitches)],
            stdout=subprocess.DEVNULL, stderr=open(self.log, 'a'))
        self.glitches = 0                  # glitches belong to the first power-up only
        end = time.monotonic() + 10.0
        while not Path(self.link).is_symlink() and time.monotonic() < end:
            time.sleep(0.02)
        assert Path(self.link).is_symlink(), self.log.read_text()

    def unplug(self):
        self.proc.kill()                   # power gone: no goodbye
        self.proc.wait()
        Path(self.link).unlink(missing_ok=True)

    def restart(self, pause=0.5):
        self.unplug()
        time.sleep(pause)
        self.plug()

    def stop_delays_ms(self):
        """From the harness: ms from the last host byte to the drives switching off."""
        return [float(m) for m in re.findall(r'drives off at [\d.]+ s, ([\d.]+) ms',
                                             self.log.read_text())]

    def close(self):
        if self.proc.poll() is None:
            self.proc.terminate()
            self.proc.wait(timeout=10)


FIRMWARE_ELF = 'firmware/build-mega2560/firmware.elf'


@pytest.fixture(scope='session')
def firmware_built():
    """Build the firmware and the simavr harness once (scripts/firmware.sh)."""
    res = subprocess.run(['bash', 'scripts/firmware.sh'], cwd=ROOT, capture_output=True,
                         text=True, timeout=1200)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]


@pytest.fixture(params=DEVICES)
def device_kind(request):
    if request.param == 'firmware':
        request.getfixturevalue('firmware_built')
    return request.param


def Device(kind, path, options=None):  # noqa: N802 - a factory that reads like a class
    return (EmulatorDevice if kind == 'emulator' else FirmwareDevice)(path, options)


class Bench:
    """Bridge (+ optional proxy) in a private context, a helper that commands and listens."""

    def __init__(self, port, params=(), nodes=()):
        # as spin_node does in the node processes: the test process's heap out of the
        # collector's way, so a full collection cannot stall the link threads for 80 ms
        gc.freeze()
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.bridge = BridgeNode(context=self.ctx, parameter_overrides=[
            Parameter('port', value=str(port)), *params])
        self.helper = rclpy.create_node('helper', context=self.ctx)
        self.joints, self.diag = [], []
        self.command = None            # (u1, u2) published at 200 Hz when set
        self.helper.create_subscription(JointState, '/vsa/joint_states', self._on_joints,
                                        PIPELINE_QOS)
        self.helper.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 50)
        self.pub = self.helper.create_publisher(JointState, '/vsa/command', PIPELINE_QOS)
        self.helper.create_timer(RIG.ts, self._tick)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        for n in (self.bridge, self.helper, *nodes):
            self.ex.add_node(n)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while not self.stop.is_set() and self.ctx.ok():
            self.ex.spin_once(timeout_sec=0.01)

    def _on_joints(self, msg):
        self.joints.append((to_sec(msg.header.stamp), time.monotonic(), *msg.position))

    def _on_diag(self, msg):
        for s in msg.status:
            if s.name.endswith('bridge: link'):
                self.diag.append((time.monotonic(), s.level, s.message,
                                  {kv.key: kv.value for kv in s.values}))

    def _tick(self):
        if self.command is not None:
            self.pub.publish(joint_state(time.time(), ('q1', 'q2'), velocity=self.command))

    @property
    def state(self):
        return self.bridge.session.state

    @property
    def stats(self):
        return self.bridge.session.stats

    def wait(self, cond, timeout, what):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if cond():
                return
            time.sleep(0.01)
        raise AssertionError(f'timed out after {timeout} s waiting for {what}; bridge state '
                             f'{self.state}, stats {self.stats}, problem '
                             f'{self.bridge.open_problem!r}')

    def ready(self, timeout=15.0):
        self.wait(lambda: self.state is State.READY, timeout, 'READY')

    def close(self):
        self.stop.set()
        self.thread.join(timeout=5)
        self.bridge.destroy_node()
        self.helper.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


@pytest.fixture
def link(tmp_path, device_kind):
    """device -> proxy -> bridge; yields (device, proxy, bench)."""
    made = []

    def make(options=None, faults=None, params=(), nodes=()):
        dev = Device(device_kind, tmp_path / 'device', options)
        proxy = LinkProxy(str(dev.link), tmp_path / 'proxy', faults=faults, seed=1)
        bench = Bench(proxy.path, params, nodes)
        made.extend([bench, proxy, dev])
        return dev, proxy, bench

    yield make
    for thing in made:
        thing.close()


def _stamps_increase(bench):
    t = np.array([j[0] for j in bench.joints])
    return t.size > 0 and bool(np.all(np.diff(t) > 0))


def test_homes_then_streams_joint_states_in_si(link):
    _dev, _proxy, bench = link()
    bench.ready()
    bench.command = (0.0, 0.3)
    time.sleep(2.0)
    j = np.array(bench.joints)
    assert j.shape[0] > 300
    assert _stamps_increase(bench)
    dt = np.diff(j[:, 0])
    assert np.median(dt) == pytest.approx(RIG.ts, abs=1e-6)      # the device's spacing
    rate = np.polyfit(j[-200:, 0], j[-200:, 3], 1)[0]           # q2 [rad] follows 0.3 rad/s
    assert rate == pytest.approx(0.3, rel=0.02)
    assert abs(j[-1, 0] - time.time()) < 1.0                     # host clock stamps
    d = bench.diag[-1][3]
    assert d['state'] == 'READY' and d['link'] == 'connected'
    assert float(d['latency_p50_ms']) < 20.0


def _window(bench, proxy):
    """The counts a fault window starts from (and the proxy's stall watch restarted)."""
    proxy.up.max_gap = 0.0
    return bench.stats.watchdog_trips, bench.stats.host_stalls


def _survived(bench, proxy, start):
    """READY after a fault window. A device watchdog trip in it counts against the faults
    unless this test process stalled: the bridge sent nothing for half the watchdog's 80 ms
    or more (81 ms with no byte at the device on a loaded CI machine, 73 ms without a
    command sent here), or the proxy's thread, the cable's stand-in, took nothing from the
    bridge for as long (seen under load with the bridge sending every 10 ms). At 10 % loss
    the faults alone would need 16 frames lost in a row, p = 1e-16. After a stall the bridge
    must have re-homed on its own."""
    trips = bench.stats.watchdog_trips - start[0]
    host = bench.stats.host_stalls - start[1]
    cable = proxy.up.max_gap >= 0.5e-3 * LinkConfig().watchdog_ms
    assert trips <= host or cable, ('a watchdog trip the faults caused', trips, host,
                                    proxy.up.max_gap)
    if trips:
        bench.ready()
    assert bench.state is State.READY


@pytest.mark.parametrize('loss', [0.01, 0.10])
def test_frame_loss_is_counted_and_survived(link, loss):
    _dev, proxy, bench = link()
    bench.ready()
    bench.command = (0.0, 0.2)
    start = _window(bench, proxy)
    proxy.faults = Faults(loss=loss)
    n0, lost0 = bench.stats.samples, bench.stats.lost
    time.sleep(3.0)
    proxy.faults = Faults()
    got, lost = bench.stats.samples - n0, bench.stats.lost - lost0
    n = got + lost                  # the device's frames in the window; binomial losses
    sigma = math.sqrt(n * loss * (1.0 - loss))
    assert lost > 0 and abs(lost - loss * n) <= 4.0 * sigma + 1.0, (lost, n)
    _survived(bench, proxy, start)
    assert _stamps_increase(bench)
    bench.wait(lambda: any(lvl == DiagnosticStatus.WARN and 'lost' in msg
                           for _t, lvl, msg, _v in bench.diag), 2.0, 'a WARN naming the losses')


def test_corrupt_duplicated_reordered_frames(link):
    _dev, proxy, bench = link()
    bench.ready()
    bench.command = (0.0, 0.2)
    start = _window(bench, proxy)
    proxy.faults = Faults(corrupt=0.05, duplicate=0.05, reorder=0.05)
    time.sleep(3.0)
    proxy.faults = Faults()
    s = bench.stats
    assert s.bad_frames > 5 and s.duplicates > 5 and s.reordered > 5
    _survived(bench, proxy, start)
    assert _stamps_increase(bench)       # nothing published twice or out of order


def test_stall_stops_motors_reports_error_and_recovers_without_runaway(link):
    dev, proxy, bench = link()
    bench.ready()
    bench.command = (0.0, 0.3)
    time.sleep(0.5)
    trips0 = bench.stats.watchdog_trips
    t_stall = time.monotonic()
    proxy.stall(0.2)
    bench.wait(lambda: bench.stats.watchdog_trips > trips0, 3.0, 'the device watchdog')
    # the device's own clock: motors stopped at most 100 ms after the last valid command
    if dev.core is not None:
        assert dev.core.tripped_at - dev.core.last_valid <= 0.100
    else:
        delays = dev.stop_delays_ms()
        assert delays and delays[-1] <= 100.0, delays
    bench.wait(lambda: any(t > t_stall and lvl == DiagnosticStatus.ERROR
                           for t, lvl, _m, _v in bench.diag), 1.5, 'diagnostics ERROR')
    first_error = min(t for t, lvl, _m, _v in bench.diag
                      if t > t_stall and lvl == DiagnosticStatus.ERROR)
    assert first_error - t_stall <= 1.0
    bench.ready(timeout=15.0)                   # re-homed on its own
    time.sleep(1.0)
    r = np.array([j[4] for j in bench.joints])
    assert np.all(np.abs(r) < 1.0)              # no runaway: the output stayed in range
    assert bench.stats.homing_attempts >= 2


def test_unplug_then_reconnect_and_rehome(link):
    dev, _proxy, bench = link()
    bench.ready()
    homings = bench.stats.homing_attempts
    dev.restart()
    # the proxy keeps its port; the device behind it is new: the bridge sees silence, goes
    # stale, reopens and treats the device as new (hello, re-home)
    bench.wait(lambda: bench.state is not State.READY, 5.0, 'the link loss')
    bench.ready(timeout=20.0)
    assert bench.stats.homing_attempts > homings
    n = len(bench.joints)
    time.sleep(0.5)
    assert len(bench.joints) > n + 50


def test_emulator_killed_and_restarted_on_the_same_port(tmp_path, device_kind):
    dev = Device(device_kind, tmp_path / 'device')
    bench = Bench(dev.link)
    try:
        bench.ready()
        dev.unplug()                          # the port disappears (USB unplugged)
        bench.wait(lambda: bench.state is State.DISCONNECTED, 5.0, 'DISCONNECTED')
        bench.wait(lambda: 'does not exist' in bench.bridge.open_problem, 5.0,
                   'the missing-port message')
        dev.plug()                            # plugged in again
        bench.ready(timeout=20.0)
        assert bench.stats.reconnects >= 1
    finally:
        bench.close()
        dev.close()


def test_off_centre_homing_is_repeated_until_centred(link):
    _dev, _proxy, bench = link(options=DeviceOptions(off_centre_homings=2))
    bench.ready(timeout=20.0)
    # two forced off-centre, then centred; a watchdog trip (a host stall) restarts homing
    s = bench.stats
    assert 3 <= s.homing_attempts <= 3 + s.watchdog_trips, s
    assert abs(bench.bridge.session.last_r) <= 0.02


def _through_a_stall(bench, attempt):
    """``attempt()`` (it asserts), and once more if it failed while this test process
    stalled (a loaded CI machine: the bridge sent no command for half the watchdog, the
    device tripped it, as it should): then the bridge must re-home on its own (the lever,
    driven at full rate till the trip, may be far from home) before the second try. Seen
    twice: a 52 ms stall 0.1 s into the saturated command, still homing 3 s later; one
    stall and one trip in the stale-command window."""
    stalls = bench.stats.host_stalls
    try:
        attempt()
    except AssertionError:
        if bench.stats.host_stalls == stalls:
            raise
        bench.ready()
        attempt()


def _wait_through_a_stall(bench, cond, timeout, what):
    """``bench.wait``, tried again after a stall of this process (``_through_a_stall``)."""
    _through_a_stall(bench, lambda: bench.wait(cond, timeout, what))


def test_absurd_nan_inf_setpoints_are_clamped_or_refused(link):
    dev, _proxy, bench = link()
    bench.ready()
    bench.command = (0.0, 1e6)
    bench.wait(lambda: bench.stats.clamped > 10, 3.0, 'host clamping')
    _wait_through_a_stall(bench, lambda: bench.stats.saturated > 10, 3.0,
                          'device saturation bit')
    if dev.core is not None:
        assert dev.core.setpoint[1] == dev.core.opt.max_rate2    # clamped, not wrapped
    bench.command = (0.0, -1e6)
    n = bench.stats.saturated
    _wait_through_a_stall(bench, lambda: bench.stats.saturated > n + 10, 3.0,
                          'negative clamp')
    if dev.core is not None:
        assert dev.core.setpoint[1] == -dev.core.opt.max_rate2
    for bad in (math.nan, math.inf, -math.inf):
        bench.command = (0.0, bad)
        n = bench.stats.refused
        bench.wait(lambda: bench.stats.refused > n + 5, 3.0, f'refusing {bad}')
        time.sleep(0.05)
        if dev.core is not None:
            assert dev.core.setpoint == (0, 0)
    bench.command = None
    assert bench.state is State.READY
    bench.wait(lambda: any('clamped' in m for _t, _l, m, _v in bench.diag), 3.0, 'WARN')


def test_stale_commands_send_zero_and_keep_the_device_enabled(link):
    """Once the host's commands go stale the bridge sends zero velocity and the device stays
    enabled (tried again after a stall of this process, ``_through_a_stall``)."""
    dev, _proxy, bench = link()
    bench.ready()
    _through_a_stall(bench, lambda: _stale_window(dev, bench))


def _stale_window(dev, bench):
    """A moving command, then none for 0.5 s: zero velocity sent, the device enabled."""
    bench.command = (0.0, 0.5)
    time.sleep(0.5)
    assert dev.core is None or dev.core.setpoint[1] != 0
    trips = bench.stats.watchdog_trips
    bench.command = None
    time.sleep(0.5)
    if dev.core is not None:
        assert dev.core.setpoint == (0, 0) and dev.core.enabled and not dev.core.latched
    status = bench.bridge.session.last_sample.status
    assert status & Status.ENABLED and not status & Status.WATCHDOG
    assert bench.stats.watchdog_trips == trips and bench.state is State.READY
    q2 = [j[3] for j in bench.joints[-20:]]
    assert max(q2) - min(q2) < 0.01                     # zero velocity: q2 stands still
    assert bench.bridge.session.command_stale(time.time())


def test_live_parameters_validated(link):
    dev, _proxy, bench = link()
    bench.ready()
    b = bench.bridge
    for name, value, why in (('baud', 300000, 'not one of'), ('scale_q2', 0, ''),
                             ('watchdog_ms', 500, ''), ('center_tolerance', math.nan, ''),
                             ('port', '', 'serial device')):
        res = b.set_parameters([Parameter(name, value=value)])[0]
        assert not res.successful, name
        assert why in res.reason
    res = b.set_parameters([Parameter('scale_q2', value=20)])[0]
    assert res.successful
    bench.wait(lambda: not bench.bridge.session._config_pending, 2.0, 'the CONFIG_ACK')
    assert dev.core is None or dev.core.scale == (1, 20)
    bench.command = (0.0, 0.4)
    time.sleep(1.0)
    j = np.array(bench.joints[-100:])
    assert np.polyfit(j[:, 0], j[:, 3], 1)[0] == pytest.approx(0.4, rel=0.02)
    assert bench.state is State.READY


def test_port_that_does_not_exist(tmp_path):
    bench = Bench(tmp_path / 'ttyNOPE')
    try:
        bench.wait(lambda: bench.bridge.open_problem, 3.0, 'an error')
        msg = bench.bridge.open_problem
        assert str(tmp_path / 'ttyNOPE') in msg and 'does not exist' in msg
        bench.wait(lambda: any(lvl == DiagnosticStatus.ERROR and 'does not exist' in m
                               for _t, lvl, m, _v in bench.diag), 3.0, 'diagnostics ERROR')
    finally:
        bench.close()


def test_watchdog_parameter_is_held_to_the_stop_promise(tmp_path):
    """The node's watchdog_ms range is the link's cap at the rig's 200 Hz."""
    bench = Bench(tmp_path / 'ttyNOPE')
    try:
        b = bench.bridge
        (rng,) = b.describe_parameter('watchdog_ms').integer_range
        assert (rng.from_value, rng.to_value) == (WATCHDOG_MS_MIN, WATCHDOG_MS_HOST_MAX)
        ok = b.set_parameters([Parameter('watchdog_ms', value=WATCHDOG_MS_HOST_MAX)])[0]
        assert ok.successful and b.session.cfg.watchdog_ms == WATCHDOG_MS_HOST_MAX
        late = b.set_parameters([Parameter('watchdog_ms', value=WATCHDOG_MS_HOST_MAX + 1)])[0]
        assert not late.successful and b.session.cfg.watchdog_ms == WATCHDOG_MS_HOST_MAX
    finally:
        bench.close()


def test_port_held_by_another_process(tmp_path, device_kind):
    dev = Device(device_kind, tmp_path / 'device')
    holder = serial.Serial(str(dev.link), 115200, exclusive=True)
    bench = Bench(dev.link)
    try:
        bench.wait(lambda: 'held by another process' in bench.bridge.open_problem, 3.0,
                   'the held-port message')
        holder.close()
        bench.ready()                      # connects once it is free
    finally:
        bench.close()
        holder.close()
        dev.close()


def test_a_device_that_is_not_ours(tmp_path):
    dev = ForeignDevice(tmp_path / 'gps').start()
    bench = Bench(dev.link)
    try:
        bench.wait(lambda: 'not a vss_ros device' in bench.bridge.open_problem, 6.0,
                   'the foreign-device message')
        assert str(dev.link) in bench.bridge.open_problem
        assert bench.joints == []
    finally:
        bench.close()
        dev.close()


def test_controller_holds_integrators_over_a_gap_and_resumes_without_a_jump():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    ctrl = ControllerNode(context=ctx)
    helper = rclpy.create_node('helper', context=ctx)
    cmds = []
    helper.create_subscription(JointState, '/vsa/command',
                               lambda m: cmds.append((to_sec(m.header.stamp), *m.velocity)),
                               PIPELINE_QOS)
    pub = helper.create_publisher(JointState, '/vsa/joint_states', PIPELINE_QOS)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(ctrl)
    ex.add_node(helper)
    try:
        end = time.monotonic() + 3.0
        while ctrl.count_publishers('/vsa/joint_states') < 1 and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        t, q2 = 100.0, 0.0

        def send(n):
            nonlocal t
            for _ in range(n):
                pub.publish(joint_state(t, ('q1', 'q2', 'r'), (0.019, q2, q2)))
                t += RIG.ts
                for _ in range(3):
                    ex.spin_once(timeout_sec=0.01)

        send(300)
        integ = ctrl.integ.copy()
        before = np.array(cmds[-1][1:])
        t += 0.4                               # 400 ms without joint_states (link stall)
        send(1)
        assert ctrl.gaps == 1
        np.testing.assert_allclose(ctrl.integ, integ, atol=np.abs(integ).max() * 0.05 + 1e-6)
        after = np.array(cmds[-1][1:])
        assert abs(after[1] - before[1]) < 0.2 * max(abs(before[1]), 0.05)
    finally:
        ex.shutdown()
        ctrl.destroy_node()
        helper.destroy_node()
        rclpy.try_shutdown(context=ctx)
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
