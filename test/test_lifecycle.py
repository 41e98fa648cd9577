"""The bridge as a managed node, driven through the standard lifecycle services.

``~/change_state`` and ``~/get_state`` (lifecycle_msgs) from a client node, against the device
emulator and the firmware in simavr over real ptys (test_bridge's devices), real DDS on
loopback. The drives' state is read on the device: the emulator's core, the firmware
harness's log of the drives switching off.
"""
import gc
import threading
import time

from lifecycle_msgs.msg import TransitionEvent
from lifecycle_msgs.srv import ChangeState, GetState
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
import serial
from std_srvs.srv import Trigger
from test_bridge import Device, device_kind, firmware_built  # noqa: F401 - fixtures

from vss_ros.link import State
from vss_ros.nodes.bridge_node import BridgeNode
from vss_ros.nodes.common import make_executor, PIPELINE_QOS
from vss_ros.protocol import Homing, Status
from vss_ros_sim.device import DeviceOptions

pytestmark = [pytest.mark.ros, pytest.mark.device]


class Managed:
    """A bridge with ``autostart`` false on the executor the node processes spin, and a
    client node (its own executor) that calls its lifecycle services and listens."""

    def __init__(self, port, params=()):
        gc.freeze()         # as spin_node does: no full collection stalls the link thread
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.bridge = BridgeNode(context=self.ctx, parameter_overrides=[
            Parameter('port', value=str(port)), Parameter('autostart', value=False), *params])
        self.client = rclpy.create_node('lifecycle_client', context=self.ctx)
        self.change = self.client.create_client(ChangeState, '/vsa/bridge/change_state')
        self.get = self.client.create_client(GetState, '/vsa/bridge/get_state')
        self.joints, self.events = [], []
        self.client.create_subscription(JointState, '/vsa/joint_states',
                                        lambda m: self.joints.append(time.monotonic()),
                                        PIPELINE_QOS)
        self.client.create_subscription(
            TransitionEvent, '/vsa/bridge/transition_event',
            lambda m: self.events.append((m.start_state.label, m.goal_state.label)), 50)
        self.stop = threading.Event()
        self.threads = []
        for node, ex in ((self.bridge, make_executor(self.ctx)),
                         (self.client, SingleThreadedExecutor(context=self.ctx))):
            ex.add_node(node)
            self.threads.append(threading.Thread(target=self._spin, args=(ex,), daemon=True))
            self.threads[-1].start()
        # discovery of the services can take seconds on a loaded machine; a bench that
        # cannot start stops its threads (none left spinning into the next test)
        if not (self.change.wait_for_service(30.0) and self.get.wait_for_service(30.0)):
            self.close()
            raise AssertionError('the lifecycle services were not discovered within 30 s')

    def _spin(self, ex):
        while not self.stop.is_set() and self.ctx.ok():
            ex.spin_once(timeout_sec=0.01)

    def request(self, label):
        """Send the transition ``label``; a future of its ChangeState response."""
        req = ChangeState.Request()
        req.transition.label = label
        return self.change.call_async(req)

    @staticmethod
    def result(future, timeout=40.0):
        end = time.monotonic() + timeout
        while not future.done() and time.monotonic() < end:
            time.sleep(0.01)
        assert future.done(), 'no answer from ~/change_state'
        return future.result().success

    def transition(self, label, timeout=40.0):
        return self.result(self.request(label), timeout)

    def state(self):
        future = self.get.call_async(GetState.Request())
        end = time.monotonic() + 10.0
        while not future.done() and time.monotonic() < end:
            time.sleep(0.01)
        assert future.done(), 'no answer from ~/get_state'
        return future.result().current_state.label

    @property
    def session(self):
        return self.bridge.session

    def wait(self, cond, timeout, what):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if cond():
                return
            time.sleep(0.005)
        raise AssertionError(f'timed out after {timeout} s waiting for {what}; lifecycle '
                             f'{self.bridge.lifecycle_state}, link {self.session.state}, '
                             f'events {self.events}')

    def close(self):
        self.stop.set()
        for t in self.threads:
            t.join(timeout=5)
        self.bridge.destroy_node()
        self.client.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


@pytest.fixture
def managed(tmp_path, device_kind):  # noqa: F811 - the fixture imported above
    """device -> managed bridge; yields make(options, params) -> (device, bench)."""
    made = []

    def make(options=None, params=()):
        dev = Device(device_kind, tmp_path / 'device', options)
        made.append(dev)
        bench = Managed(dev.link, params)
        made.insert(0, bench)
        return dev, bench

    yield make
    for thing in made:
        thing.close()


def _enabled(dev, bench):
    """The drives are enabled, as the device says (its last sample's status)."""
    if dev.core is not None:
        return dev.core.enabled
    s = bench.session.last_sample
    return s is not None and bool(s.status & Status.ENABLED)


def _port_free(path):
    """The port can be opened exclusively: the bridge has closed it."""
    try:
        serial.Serial(str(path), 115200, exclusive=True).close()
        return True
    except serial.SerialException:
        return False


def test_each_transition_does_what_it_says(managed):
    dev, b = managed()
    assert b.state() == 'unconfigured'
    time.sleep(0.3)
    assert b.session.state is State.DISCONNECTED and _port_free(dev.link)
    assert b.transition('configure')
    assert b.state() == 'inactive'
    assert b.session.hello is not None and b.session.state is State.UNHOMED
    n = b.session.stats.samples
    b.wait(lambda: b.session.stats.samples > n + 20, 2.0, 'samples while inactive')
    assert not _enabled(dev, b) and b.joints == []        # drives off, nothing published
    assert b.transition('activate')
    assert b.state() == 'active' and b.session.state is State.READY
    b.wait(lambda: len(b.joints) > 100, 3.0, 'joint_states')
    assert _enabled(dev, b)
    assert b.transition('deactivate')
    assert b.state() == 'inactive'
    b.wait(lambda: not _enabled(dev, b), 1.0, 'the drives disabled')
    time.sleep(0.2)
    n, samples = len(b.joints), b.session.stats.samples
    time.sleep(0.5)
    assert len(b.joints) == n                              # no joint_states while inactive
    assert b.session.stats.samples > samples + 50          # ... and the port kept
    assert not _port_free(dev.link)
    assert b.transition('activate')                       # homes again
    assert b.state() == 'active' and _enabled(dev, b)
    assert b.transition('deactivate') and b.transition('cleanup')
    assert b.state() == 'unconfigured'
    b.wait(lambda: _port_free(dev.link), 2.0, 'the port closed')
    assert b.transition('shutdown')
    assert b.state() == 'finalized'
    assert [e for e in b.events if e[1] == 'errorprocessing'] == []


def test_configure_refuses_a_device_of_another_rig(managed):
    _dev, b = managed(params=[Parameter('rig.output_encoder_bits', value=14)])
    assert not b.transition('configure')
    assert b.state() == 'unconfigured'
    assert 'another rig' in b.bridge.transition_error
    assert 'output encoder 10 bit' in b.bridge.transition_error
    assert b.session.state is State.DISCONNECTED


def test_configure_refuses_a_missing_port(tmp_path):
    b = Managed(tmp_path / 'ttyNOPE')
    try:
        assert not b.transition('configure')
        assert b.state() == 'unconfigured'
        assert 'does not exist' in b.bridge.transition_error
        assert b.transition('configure') is False           # asked again: same answer
    finally:
        b.close()


def test_shutdown_while_homing_stops_the_drives(managed, device_kind):  # noqa: F811
    # the emulator homes slowly (one motor revolution off the index at 0.02 rad/s, ~5 s);
    # the firmware's index search takes its own time: the shutdown comes as soon as the
    # device reports HOMING
    options = DeviceOptions(off_centre_homings=1, homing_speed=0.02)
    dev, b = managed(options=options)
    assert b.transition('configure')
    offs = len(dev.stop_delays_ms()) if dev.core is None else 0
    activating = b.request('activate')
    b.wait(lambda: b.session.last_sample is not None
           and b.session.last_sample.homing is Homing.HOMING and _enabled(dev, b), 5.0,
           'the device homing')
    assert b.bridge.lifecycle_state == 'activating'
    assert b.state() == 'activating'                  # ~/get_state answers meanwhile
    assert b.transition('shutdown', timeout=5.0)
    assert not b.result(activating, timeout=5.0)      # the activation did not complete
    assert b.state() == 'finalized'
    if dev.core is not None:
        assert not dev.core.enabled and dev.core.homing is not Homing.HOMING
        time.sleep(0.2)                                   # the drive's lag runs out
        q2 = dev.core.plant.s[1]
        time.sleep(0.3)
        # the lever stands still: homing would have moved it 6e-3 rad in 0.3 s
        assert abs(dev.core.plant.s[1] - q2) < 1e-5
    else:
        b.wait(lambda: len(dev.stop_delays_ms()) > offs, 2.0, 'the drives switched off')
    assert _port_free(dev.link) and b.joints == []


def test_activate_that_fails_reports_it_and_stays_safe(managed):
    # each homing ends a motor revolution off centre, two attempts allowed
    dev, b = managed(options=DeviceOptions(off_centre_homings=2),
                     params=[Parameter('max_homing_attempts', value=2)])
    assert b.transition('configure')
    assert not b.transition('activate')
    assert b.state() == 'inactive'
    assert 'after homing' in b.bridge.transition_error
    assert b.session.state is State.FAULT
    b.wait(lambda: not _enabled(dev, b), 1.0, 'the drives disabled')
    time.sleep(0.3)
    assert b.joints == [] and not _enabled(dev, b)
    assert [e for e in b.events if e[1] == 'errorprocessing'] == []
    assert b.transition('activate')                   # the next homing is centred
    assert b.state() == 'active'
    b.wait(lambda: len(b.joints) > 50, 3.0, 'joint_states')


def test_a_lost_device_goes_through_error_processing_to_unconfigured(managed):
    dev, b = managed(params=[Parameter('reconnect_after', value=0.5)])
    assert b.transition('configure') and b.transition('activate')
    dev.unplug()
    b.wait(lambda: ('errorprocessing', 'unconfigured') in b.events, 5.0, 'unconfigured')
    assert ('deactivating', 'errorprocessing') in b.events
    assert b.state() == 'unconfigured'
    time.sleep(0.5)
    assert b.state() == 'unconfigured'                # autostart false: it stays there
    dev.plug()
    assert b.transition('configure') and b.transition('activate')
    assert b.state() == 'active'


def test_a_fault_while_active_goes_through_error_processing(managed):
    dev, b = managed(options=DeviceOptions(homing_speed=0.01))
    assert b.transition('configure') and b.transition('activate')
    # a homing that does not finish in time: the firmware's index search takes ~2 s, the
    # emulator's next homing ends a revolution off the index (~10 s at 0.01 rad/s)
    assert b.bridge.set_parameters([Parameter('homing_timeout', value=0.5)])[0].successful
    if dev.core is not None:
        dev.core.opt = DeviceOptions(off_centre_homings=dev.core.homings + 1,
                                     homing_speed=0.01)
    offs = len(dev.stop_delays_ms()) if dev.core is None else 0
    home = b.client.create_client(Trigger, '/vsa/bridge/home')
    assert home.wait_for_service(5.0)
    future = home.call_async(Trigger.Request())
    b.wait(future.done, 5.0, 'the ~/home answer')
    assert future.result().success
    b.wait(lambda: ('errorprocessing', 'unconfigured') in b.events, 5.0, 'unconfigured')
    assert ('deactivating', 'errorprocessing') in b.events
    assert 'homing did not finish' in b.bridge.open_problem
    if dev.core is not None:
        assert not dev.core.enabled
    else:
        b.wait(lambda: len(dev.stop_delays_ms()) > offs, 2.0, 'the drives switched off')
    assert _port_free(dev.link)


def test_ctrl_c_while_homing_stops_the_drives(tmp_path):
    """``ros2 run vss_ros bridge`` (autostart) interrupted while the device homes: the
    process ends and the drives are off (the emulator in this process says so)."""
    import os
    import signal
    import subprocess
    import sys

    from vss_ros.apps.graph import localhost_env
    from vss_ros.rig import load_rig
    from vss_ros_sim.device import DeviceCore, PtyDevice
    core = DeviceCore(load_rig(), options=DeviceOptions(off_centre_homings=1,
                                                         homing_speed=0.02))
    pty = PtyDevice(core, tmp_path / 'device').start()
    log = tmp_path / 'bridge.log'
    proc = subprocess.Popen([sys.executable, '-m', 'vss_ros.nodes.bridge_node', '--ros-args',
                             '-r', '__ns:=/vsa', '-p', f'port:={tmp_path / "device"}'],
                            env=localhost_env(dict(os.environ)), stdout=subprocess.DEVNULL,
                            stderr=open(log, 'w'))
    try:
        end = time.monotonic() + 60.0
        while not (core.homing is Homing.HOMING and core.enabled) and time.monotonic() < end:
            assert proc.poll() is None, log.read_text()
            time.sleep(0.005)
        assert core.homing is Homing.HOMING and core.enabled, log.read_text()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=10) is not None
        assert not core.enabled and core.homing is not Homing.HOMING, log.read_text()
        assert not core.latched and core.setpoint == (0, 0)   # disabled, not the watchdog
    finally:
        if proc.poll() is None:
            proc.kill()
        pty.close()
