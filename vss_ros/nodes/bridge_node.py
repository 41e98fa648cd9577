"""bridge: the rig's Arduino over a serial port <-> joint_states, command, /diagnostics.

Interchangeable with ``plant_sim``: it publishes ``joint_states`` (README: nodes and topics:
q1 [m], q2 [rad], r [rad] from the encoder counts through the rig file) and subscribes ``command``
(velocity setpoints [m/s, rad/s]). A reader thread owns the open port, the decoder and the
``link.LinkSession`` (handshake, homing state machine, scaling, watchdog keep-alive, clock
mapping); it publishes each sample as it arrives. joint_states are published only while
active and READY (homed and centred), so nothing downstream sees homing moves or
un-referenced counters. The reader is not pyserial's ``serial.threaded.ReaderThread``: the
session must be polled through silence too (hello retries, the keep-alive that feeds the
device watchdog, the stale-link timeout).

A managed node (``lifecycle_msgs``, REP 2000's driver pattern): *configure* opens the port,
does HELLO and CONFIG and checks the device against the rig file (refused with the reason in
the log and on /diagnostics); *activate* enables the drives and homes, and succeeds once the
output is centred (else fails with the drives disabled); *deactivate* stops and disables the
drives and keeps the port; *cleanup* closes it; *shutdown* stops the drives first, from any
state. A lost device (port error, no frame for ``reconnect_after`` s) or a FAULT while active
goes through error processing back to unconfigured. ``autostart`` (default true) configures
and activates at start and again after a lost device, with back-off (the device may be
plugged in later); a FAULT waits for the user. While a transition waits for the device, a
shutdown request on ``~/change_state`` stops it (the drives stop, then the node shuts down).

``ros2 run vss_ros bridge --ros-args -p port:=/dev/ttyACM0 [-p autostart:=false]``, then
``ros2 lifecycle set /vsa/bridge configure`` / ``activate``. Services: ``~/home``
(std_srvs/Trigger) re-homes while active; ``~/enable`` (std_srvs/SetBool) false stops and
disables the drives, true re-homes (active only).
"""
from __future__ import annotations

import math
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from sensor_msgs.msg import JointState
import serial
from std_srvs.srv import SetBool, Trigger

from vss_ros.link import LinkConfig, LinkFault, LinkSession, State
from vss_ros.link_limits import SCALE_MAX, SCALE_MIN, watchdog_max_ms, WATCHDOG_MS_MIN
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
    string,
)
from vss_ros.nodes.conversions import status
from vss_ros.nodes.joint_state_cdr import JointStateDecoder, JointStateEncoder

JOINTS = ('q1', 'q2', 'r')
BAUDS = (57600, 115200, 230400, 250000, 460800, 500000, 921600, 1000000, 2000000)
# parameter -> LinkConfig field
LINK_PARAMS = {'scale_q1': 'scale1', 'scale_q2': 'scale2', 'watchdog_ms': 'watchdog_ms',
               'command_timeout': 'command_timeout', 'link_timeout': 'link_timeout',
               'center_tolerance': 'center_tolerance',
               'max_homing_attempts': 'max_homing_attempts',
               'homing_timeout': 'homing_timeout', 'auto_home': 'auto_home',
               'clock_window': 'clock_window'}
SHUTDOWNS = (Transition.TRANSITION_UNCONFIGURED_SHUTDOWN, Transition.TRANSITION_INACTIVE_SHUTDOWN,
             Transition.TRANSITION_ACTIVE_SHUTDOWN)


def open_error(port: str, exc: Exception) -> str:
    """One line: what is wrong with ``port`` and what to do."""
    text = str(exc)
    if 'No such file' in text or 'could not open port' in text and 'Errno 2' in text:
        return (f"port {port} does not exist: plug in the rig's Arduino or set the port "
                'parameter (-p port:=/dev/ttyACM0; ls /dev/ttyACM* /dev/ttyUSB*)')
    if 'exclusively lock' in text or 'Resource temporarily unavailable' in text:
        return (f'port {port} is held by another process: close it (fuser -v {port}); the '
                'bridge connects when it is free')
    if 'Permission denied' in text or 'Errno 13' in text:
        return (f'no permission to open {port}: add your user to the dialout group '
                '(sudo usermod -aG dialout $USER, then log in again)')
    return f'cannot open {port}: {text}'


class _SerialTx:
    """The session's transport: the open port (writes under the session lock)."""

    def __init__(self) -> None:
        self.port: serial.Serial | None = None

    def write(self, data: bytes) -> int:
        if self.port is None:
            return 0
        try:
            return self.port.write(data)
        except (serial.SerialException, OSError):
            return 0      # the port is gone: the reader thread sees it and reconnects


class BridgeNode(LifecycleNode):
    def __init__(self, **kwargs) -> None:
        super().__init__('bridge', namespace=kwargs.pop('namespace', '/vsa'), **kwargs)
        self.rig = declare_rig(self)
        d = LinkConfig()
        self.declare_parameter('port', '/dev/ttyACM0', string('serial port of the device'))
        self.declare_parameter('baud', 115200, integer(f'baud rate, one of {BAUDS}',
                                                       BAUDS[0], BAUDS[-1]))
        self.declare_parameter('autostart', True, boolean(
            'configure and activate at start and after a lost device (false: wait for '
            'ros2 lifecycle set)'))
        self.declare_parameter('scale_q1', d.scale1, integer(
            'motor-1 counts/s per setpoint LSB', SCALE_MIN, SCALE_MAX))
        self.declare_parameter('scale_q2', d.scale2, integer(
            'motor-2 counts/s per setpoint LSB', SCALE_MIN, SCALE_MAX))
        self.declare_parameter('watchdog_ms', d.watchdog_ms, integer(
            'device watchdog: motors stop after this silence [ms]', WATCHDOG_MS_MIN,
            watchdog_max_ms(self.rig.sample_rate)))
        self.declare_parameter('command_timeout', d.command_timeout,
                               double('commands older than this are stale: zero velocity is '
                                      'sent', 's', 0.005, 1.0))
        self.declare_parameter('link_timeout', d.link_timeout,
                               double('no frame for this long: link stale (ERROR, UNHOMED)',
                                      's', 0.02, 5.0))
        self.declare_parameter('reconnect_after', 2.0,
                               double('no frame for this long: the device is lost (error '
                                      'processing, unconfigured)', 's', 0.1, 60.0))
        self.declare_parameter('center_tolerance', d.center_tolerance,
                               double('|r| allowed after homing', 'rad', 1e-4, 0.5))
        self.declare_parameter('max_homing_attempts', d.max_homing_attempts,
                               integer('homing attempts before FAULT', 1, 20))
        self.declare_parameter('homing_timeout', d.homing_timeout,
                               double('time allowed per homing attempt', 's', 0.5, 120.0))
        self.declare_parameter('auto_home', d.auto_home,
                               boolean('while active: home again after a watchdog trip'))
        self.declare_parameter('clock_window', d.clock_window,
                               double('window of the clock-offset minimum', 's', 0.1, 600.0))
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)
        self.lock = threading.Lock()
        self.tx = _SerialTx()
        self._armed = False          # active: homing after a trip allowed (auto_home)
        self.session = LinkSession(self.rig, self.tx, self._link_config(), log=self._log)
        self.read_cmd = JointStateDecoder(('q1', 'q2'), 'velocity')
        self.write = JointStateEncoder(JOINTS)
        self.pub = self.create_lifecycle_publisher(JointState, 'joint_states', PIPELINE_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(JointState, 'command', self._on_command, PIPELINE_QOS,
                                 raw=True)
        self.create_service(Trigger, '~/home', self._srv_home)
        self.create_service(SetBool, '~/enable', self._srv_enable)
        # diagnostics at 1 Hz, and at once when the level changes (a trip, a lost link)
        self.create_timer(0.1, self._diagnostics)
        self._diag_key = None
        self._diag_time = 0.0
        self.open_problem = ''
        self.transition_error = ''    # why the last transition failed ('' when it did not)
        self._stop = threading.Event()       # the reader thread: stop
        self._closing = threading.Event()    # the node is being destroyed
        self._lost = ''                      # set by the reader: the device is gone (why)
        self._error = ''                     # the reason of an error-processing transition
        self._deferred: list = []            # shutdown requests taken during a transition
        self._reopen = False
        self._last_diag = {}
        self._trip_until = 0.0
        self._trip_host = False       # ... after this host stalled (LinkStats.host_stalls)
        self.thread: threading.Thread | None = None
        self._ser: serial.Serial | None = None
        self._bring_up = bool(self.get_parameter('autostart').value)
        self._retry_at = 0.0
        self._backoff = 0.25
        # transitions run on the executor, never in the constructor: the graph's other nodes
        # are made first (made after, they would hold the interpreter while the device homes)
        self.create_timer(0.05, self._supervise)

    # parameters -----------------------------------------------------------------------
    def _link_config(self, overrides: dict | None = None) -> LinkConfig:
        v = {f: (overrides or {}).get(p, self.get_parameter(p).value)
             for p, f in LINK_PARAMS.items()}
        v['auto_home'] = bool(v['auto_home']) and self._armed
        return LinkConfig(**v)

    def _validate(self, params):
        overrides = {p.name: p.value for p in params if p.name in LINK_PARAMS}
        for p in params:
            if p.name == 'baud' and p.value not in BAUDS:
                return refuse(f'baud {p.value} is not one of {BAUDS}')
            if p.name == 'port' and not str(p.value).strip():
                return refuse('port must name a serial device, e.g. /dev/ttyACM0')
            if isinstance(p.value, float) and not math.isfinite(p.value):
                return refuse(f'{p.name} must be finite, got {p.value}')
        if overrides:
            try:
                self._link_config(overrides).check_rate(self.rig.sample_rate)
            except (ValueError, TypeError) as exc:
                return refuse(str(exc))
        return accept()

    def _apply(self, params) -> None:
        names = {p.name for p in params}
        if names & set(LINK_PARAMS):
            self._reconfigure()
        if names & {'port', 'baud'} and self._ser is not None:
            self._reopen = True       # the supervisor takes the node down and (autostart) up

    def _reconfigure(self) -> None:
        with self.lock:
            self.session.configure(self._link_config(), time.time())

    # logging from the reader thread -------------------------------------------------------
    def _log(self, level: str, msg: str) -> None:
        # one call site per severity: rclpy refuses a call site that changes severity
        if level == 'error':
            self.get_logger().error(msg)
        elif level == 'warn':
            self.get_logger().warn(msg)
        else:
            self.get_logger().info(msg)

    def _problem(self, msg: str) -> None:
        """An ERROR once per distinct problem (autostart retries quietly)."""
        if msg != self.open_problem:
            self.get_logger().error(msg)
            self.open_problem = msg

    @property
    def lifecycle_state(self) -> str:
        """'unconfigured', 'inactive', 'active', 'finalized' or a transition's label."""
        return self._state_machine.current_state[1]

    # the port and the reader thread ---------------------------------------------------------
    def _open(self) -> str:
        """Open the port and start the handshake; '' or what is wrong (one line)."""
        port = self.get_parameter('port').value
        try:
            ser = serial.Serial(port, self.get_parameter('baud').value, timeout=0.005,
                                exclusive=True)
            ser.reset_input_buffer()
        except (serial.SerialException, OSError, ValueError) as exc:
            return open_error(port, exc)
        self._reopen = False
        self._lost = ''
        self._stop.clear()
        with self.lock:
            self._ser = ser
            self.tx.port = ser
            self.session.configure(self._link_config(), time.time())
            self.session.start(time.time())
        self.thread = threading.Thread(target=self._reader, args=(ser, port),
                                       name='vss-bridge-reader', daemon=True)
        self.thread.start()
        return ''

    def _close(self) -> None:
        """Stop the drives, stop the reader, close the port (each step only if needed)."""
        self._stop.set()
        if self.thread is not None and self.thread is not threading.current_thread():
            self.thread.join(timeout=2.0)
        self.thread = None
        with self.lock:
            if self._ser is not None:
                self.session.disable(time.time())     # motors stop before the port closes
                self.session.stats.reconnects += 1
            self.tx.port = None
            self.session.state = State.DISCONNECTED
            ser, self._ser = self._ser, None
        if ser is not None:
            try:
                ser.close()
            except (serial.SerialException, OSError):
                pass

    def _reader(self, ser: serial.Serial, port: str) -> None:
        try:
            self._serve(ser, port)
        except LinkFault as exc:
            self._lost = f'port {port}: {exc}'
        except (serial.SerialException, OSError) as exc:
            with self.lock:
                self.session.disconnected(f'{port}: {exc}')
            self._lost = f'{port}: {exc}'
        except Exception as exc:  # noqa: BLE001 - the reader thread must not die silently
            self.get_logger().error(f'bridge reader: unexpected {exc!r}')
            with self.lock:
                self.session.disconnected(f'{port}: {exc!r}')
            self._lost = f'{port}: {exc!r}'

    def _serve(self, ser: serial.Serial, port: str) -> None:
        silent_limit = self.get_parameter('reconnect_after').value
        while not self._stop.is_set():
            data = ser.read(max(1, ser.in_waiting))
            now = time.time()
            with self.lock:
                readings = self.session.receive(data, now) if data else []
                self.session.poll(now)
                # the handshake has its own timeout (and says why it failed)
                silent = (0.0 if self.session.state is State.HANDSHAKE
                          else self.session.silent_for(now))
            for r in readings:
                self.pub.publish(self.write.encode(r.t, (r.q1, r.q2, r.r)))
            if silent > silent_limit:
                msg = f'no frame from {port} for {silent:.1f} s'
                with self.lock:
                    self.session.disconnected(msg)
                self._lost = msg
                return

    # lifecycle ------------------------------------------------------------------------
    def _wait(self, done, timeout: float) -> str:
        """Wait for ``done()`` (the reader thread drives the device meanwhile): '' when it
        came, else why not. Shutdown requests on ~/change_state are taken meanwhile (the
        executor is busy in this transition) and end the wait; other requests are answered
        at once (refused: a transition is running)."""
        end = time.monotonic() + timeout
        while True:
            self._take_requests()
            if done():
                return ''
            if self._lost:
                return self._lost
            if self._deferred:
                return 'shutdown requested'
            if self._closing.is_set() or not self.context.ok():
                return 'the node is shutting down'
            if time.monotonic() > end:
                return f'the device did not answer within {timeout:g} s'
            time.sleep(0.005)

    def _take_requests(self) -> None:
        for srv in (self._service_change_state, self._service_get_state):
            while True:
                with srv.handle:
                    got = srv.handle.service_take_request(srv.srv_type.Request)
                req, header = got if got is not None else (None, None)
                if header is None:
                    break
                resp = srv.srv_type.Response()
                if srv is self._service_get_state:
                    resp.current_state.id, resp.current_state.label = (
                        self._state_machine.current_state)
                elif req.transition.label == 'shutdown' or req.transition.id in SHUTDOWNS:
                    self._deferred.append(header)   # answered once it is done
                    continue
                else:
                    resp.success = False
                srv.send_response(resp, header)

    def _fail(self, why: str) -> TransitionCallbackReturn:
        self.transition_error = why
        self.get_logger().error(why)
        return TransitionCallbackReturn.FAILURE

    def on_configure(self, state) -> TransitionCallbackReturn:
        self.transition_error = ''
        problem = self._open()
        if problem:
            self._problem(problem)
            self.transition_error = problem
            return TransitionCallbackReturn.FAILURE
        cfg = self.session.cfg
        why = self._wait(lambda: self.session.state in (State.UNHOMED, State.FAULT),
                         cfg.hello_attempts * cfg.hello_timeout + 2.0)
        if not why and self.session.state is State.FAULT:
            why = self.session.fault
            self._bring_up = False          # another rig or protocol: the user must act
        if why:
            self._close()
            self._problem(why)
            self.transition_error = why
            return TransitionCallbackReturn.FAILURE
        self.open_problem = ''
        h = self.session.hello
        self.get_logger().info(f'configured: device {h.device_id:08X} on '
                               f'{self.get_parameter("port").value}, drives disabled')
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state) -> TransitionCallbackReturn:
        self.transition_error = ''
        self._armed = True
        with self.lock:
            self.session.configure(self._link_config(), time.time())
            self.session.home(time.time())
        cfg = self.session.cfg
        why = self._wait(lambda: self.session.state in (State.READY, State.FAULT),
                         cfg.max_homing_attempts * cfg.homing_timeout + 2.0)
        if not why and self.session.state is State.READY:
            self._bring_up = False
            return super().on_activate(state)       # joint_states published from now
        self._disarm(stop=self.session.state is not State.FAULT)
        self._bring_up = False
        if self._lost:
            self._error = why
            self.transition_error = why
            self.get_logger().error(f'activate: {why}')
            return TransitionCallbackReturn.ERROR
        # a FAULT disabled the drives already and keeps its reason on /diagnostics
        return self._fail(f'activate failed, drives disabled: {why or self.session.fault}')

    def _disarm(self, stop: bool = True) -> None:
        self._armed = False
        with self.lock:
            if stop:
                self.session.disable(time.time())
            self.session.configure(self._link_config(), time.time())

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        self._disarm()
        super().on_deactivate(state)
        return TransitionCallbackReturn.ERROR if self._error else TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        self._close()
        return TransitionCallbackReturn.ERROR if self._error else TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        self._disarm()
        self._close()
        super().on_deactivate(state)
        self.get_logger().info('shut down: drives stopped, port closed')
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state) -> TransitionCallbackReturn:
        self._disarm()
        self._close()
        super().on_deactivate(state)
        why, self._error = self._error, ''
        self.get_logger().error(f'error processing: {why}; drives stopped, port closed, '
                                'unconfigured')
        self.open_problem = why
        lost = self._lost or 'no frame' in why
        self._bring_up = bool(self.get_parameter('autostart').value) and bool(lost)
        self._retry_at = time.monotonic() + self._backoff
        return TransitionCallbackReturn.SUCCESS

    def _supervise(self) -> None:
        """On the executor: a lost device or a FAULT -> error processing; autostart; a shutdown
        asked for during a transition; a new port."""
        st = self.lifecycle_state
        if self._deferred:
            if st in ('unconfigured', 'inactive', 'active'):
                self.trigger_shutdown()
            headers, self._deferred = self._deferred, []
            for header in headers:
                self._service_change_state.send_response(
                    ChangeState.Response(success=self.lifecycle_state == 'finalized'), header)
            return
        fault = st == 'active' and self.session.state is State.FAULT
        if st in ('active', 'inactive') and (self._lost or fault):
            self._error = self._lost or self.session.fault
            if st == 'active':
                self.trigger_deactivate()      # ERROR -> error processing -> unconfigured
            else:
                self.trigger_cleanup()
            return
        if st in ('active', 'inactive') and self._reopen:
            self._reopen = False
            self.get_logger().info('port or baud changed: reconnecting')
            if st == 'active':
                self.trigger_deactivate()
            self.trigger_cleanup()
            self._bring_up = bool(self.get_parameter('autostart').value)
            return
        if st == 'unconfigured' and self._bring_up and time.monotonic() >= self._retry_at:
            if self.trigger_configure() is TransitionCallbackReturn.SUCCESS:
                self._backoff = 0.25
                if not self._deferred:
                    self.trigger_activate()
            elif self._bring_up:
                self._retry_at = time.monotonic() + self._backoff
                self._backoff = min(2.0 * self._backoff, 2.0)

    # ROS side ---------------------------------------------------------------------------
    def _on_command(self, msg: bytes) -> None:
        read = read_or_warn(self, self.read_cmd, msg, 'command')
        if read is None:
            return
        u = read[1]
        with self.lock:
            _sent, warn = self.session.command(float(u[0]), float(u[1]), time.time())
        if warn:
            self.get_logger().warn(warn, throttle_duration_sec=1.0)

    def _srv_home(self, _req, resp):
        if self.lifecycle_state != 'active':
            resp.success = False
            resp.message = (f'the bridge is {self.lifecycle_state}: activate it to home '
                            '(ros2 lifecycle set /vsa/bridge activate)')
            return resp
        with self.lock:
            state = self.session.state
            if state in (State.DISCONNECTED, State.HANDSHAKE):
                resp.success, resp.message = False, f'not connected ({state.value})'
                return resp
            self.session.home(time.time())
        resp.success, resp.message = True, 'homing'
        return resp

    def _srv_enable(self, req, resp):
        if req.data and self.lifecycle_state != 'active':
            resp.success = False
            resp.message = f'the bridge is {self.lifecycle_state}: activate it instead'
            return resp
        with self.lock:
            if req.data:
                self.session.home(time.time())
            else:
                self.session.disable(time.time())
            resp.success, resp.message = True, self.session.state.value
        return resp

    def _diagnostics(self) -> None:
        now = time.time()
        with self.lock:
            s = self.session
            st, stats = s.state, s.stats
            counters = {k: getattr(stats, k) for k in (
                'frames', 'samples', 'published', 'lost', 'device_skipped', 'duplicates',
                'reordered',
                'bad_frames', 'device_errors', 'saturated', 'clamped', 'refused',
                'watchdog_trips', 'host_stalls', 'reconnects', 'homing_attempts', 'commands_sent')}
            stale, cmd_stale = s.stale, s.command_stale(now)
            fault, hello = s.fault, s.hello
            last_error = stats.last_error
        new = {k: v - self._last_diag.get(k, 0) for k, v in counters.items()}
        if new['watchdog_trips']:
            self._trip_until = now + 1.0
            self._trip_host = new['host_stalls'] > 0
        link = ('disconnected' if st is State.DISCONNECTED else 'stale' if stale
                else 'connected')
        lc = self.lifecycle_state
        if st is State.FAULT or stale or st is State.DISCONNECTED and (
                lc == 'active' or self.open_problem):
            level = DiagnosticStatus.ERROR
            message = (fault or self.open_problem or last_error
                       or f'{st.value}: link {link}')
        elif lc != 'active':
            level = DiagnosticStatus.WARN
            message = (f'{lc}: port closed' if st is State.DISCONNECTED
                       else f'{lc}: connected, drives disabled')
        elif now < self._trip_until:
            level = DiagnosticStatus.ERROR
            message = (f'device watchdog tripped (no command for {self.session.cfg.watchdog_ms} '
                       'ms): motors stopped; '
                       + ('this host stalled; ' if self._trip_host else '') + st.value)
        elif st is not State.READY:
            level, message = DiagnosticStatus.WARN, f'{st.value}: not ready for motion'
        elif new['lost'] or new['bad_frames'] or new['saturated'] or new['clamped'] \
                or new['refused'] or new['device_skipped']:
            level = DiagnosticStatus.WARN
            message = (f'READY; last second: {new["lost"]} samples lost, '
                       f'{new["device_skipped"]} skipped by the device, {new["bad_frames"]} '
                       f'bad frames, {new["saturated"] + new["clamped"]} setpoints clamped, '
                       f'{new["refused"]} refused')
        elif cmd_stale:
            level, message = DiagnosticStatus.WARN, 'READY; command input stale: zero sent'
        else:
            level, message = DiagnosticStatus.OK, 'READY'
        # at 1 Hz, and at once on a new level or link state (HOMING -> READY keeps WARN
        # when samples were lost, and must not wait a second to say so)
        if (level, st, lc) == self._diag_key and now - self._diag_time < 1.0:
            return
        with self.lock:     # percentiles only for a message that goes out (1 Hz)
            lat, jit = stats.percentiles('latency'), stats.percentiles('jitter')
        self._last_diag = counters
        dt = now - self._diag_time
        self._diag_key, self._diag_time = (level, st, lc), now
        values = {'port': self.get_parameter('port').value, 'lifecycle': lc,
                  'transition_error': self.transition_error, 'state': st.value, 'link': link,
                  **counters, 'sample_rate': f'{new["samples"] / max(dt, 1e-3):.1f}',
                  'latency_p50_ms': f'{1e3 * lat[0]:.2f}',
                  'latency_p99_ms': f'{1e3 * lat[1]:.2f}',
                  'stamp_jitter_p50_ms': f'{1e3 * jit[0]:.2f}',
                  'stamp_jitter_p99_ms': f'{1e3 * jit[1]:.2f}',
                  'command_stale': cmd_stale, 'fault': fault, 'last_error': last_error}
        if hello is not None:
            values['device'] = (f'{hello.device_id:08X} firmware {hello.firmware_major}.'
                                f'{hello.firmware_minor}.{hello.firmware_patch}')
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [status(f'{self.get_fully_qualified_name()}: link', level, message,
                             values)]
        self.pub_diag.publish(arr)
        self.latest_status = arr.status[0]

    def destroy_node(self):
        self._closing.set()
        self._armed = False
        self._close()                  # drives stopped, port closed (if still open)
        return super().destroy_node()


def main(args=None) -> None:
    spin_node(BridgeNode, args)


if __name__ == '__main__':
    main()
