"""controller: Kvsa reference -> q1 setpoint, q2 motion profile, PI loops -> /vsa/command.

Runs once per ``joint_states`` sample and stamps the command with that sample's stamp (the
time it was computed for). Time for the profile is the joint_states stamp, so the controller
follows the plant's clock whether it runs in real time or faster. ``stop`` sends zero
velocity; NaN or stale inputs also stop the motion (the report's runaway: a drive that keeps
its last velocity walks to the end stops).

When joint_states stop for more than ``stale_timeout`` (a link drop, the bridge homing) the
controller holds its integrators (it integrates only on samples) and pauses the profile's
clock, so it resumes where it left off without a jump; after a gap longer than
``restart_after`` (the rig was re-homed) it restarts the profile with empty integrators,
its ramp starting from the measured q2.
"""
from __future__ import annotations

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState

from vss_ros.controller import controller_step, ControllerGains, q1_reference
from vss_ros.nodes.common import (
    accept,
    boolean,
    declare_rig,
    double,
    PIPELINE_QOS,
    read_or_warn,
    refuse,
    spin_node,
    string,
)
from vss_ros.nodes.joint_state_cdr import JointStateDecoder, JointStateEncoder
from vss_ros.profiles import KINDS, Profile, ProfileError

PROFILE_PARAMS = ('profile', 'center', 'amplitude', 'frequency', 'ramp', 'seed')
GAIN_PARAMS = ('kp1', 'ki1', 'kp2', 'ki2', 'u1_max', 'u2_max')


class ControllerNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('controller', namespace=kwargs.pop('namespace', '/vsa'), **kwargs)
        self.rig = declare_rig(self)
        self.declare_parameter('kvsa_reference', 400.0,
                               double('zero-deflection stiffness reference', 'Nm/rad', 1.0,
                                      900.0))
        self.declare_parameter('profile', 'sine', string(f'q2 profile: {", ".join(KINDS)}'))
        self.declare_parameter('center', 0.15, double('q2 profile centre', 'rad', -1.0, 1.0))
        self.declare_parameter('amplitude', 0.05, double('q2 profile amplitude', 'rad', 0.0, 0.5))
        self.declare_parameter('frequency', 0.5, double('q2 profile frequency', 'Hz', 0.01, 20.0))
        self.declare_parameter('ramp', 1.0, double('approach ramp duration', 's', 0.01, 60.0))
        self.declare_parameter('seed', 0)
        g = ControllerGains()
        for name, unit, high in (('kp1', '1/s', 500.0), ('ki1', '1/s^2', 5000.0),
                                 ('kp2', '1/s', 500.0), ('ki2', '1/s^2', 5000.0),
                                 ('u1_max', 'm/s', 0.1), ('u2_max', 'rad/s', 20.0)):
            self.declare_parameter(name, float(getattr(g, name)),
                                   double(f'controller {name}', unit, 0.0, high))
        self.declare_parameter('stop', False, boolean('send zero velocity'))
        self.declare_parameter('stale_timeout', 0.05,
                               double('a joint_states gap longer than this pauses the profile '
                                      'and holds the integrators', 's', 0.001, 10.0))
        self.declare_parameter('restart_after', 1.0,
                               double('a gap longer than this restarts the profile', 's',
                                      0.01, 600.0))
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)
        self.read = JointStateDecoder(('q1', 'q2'))
        self.write = JointStateEncoder(('q1', 'q2'), ('velocity',))
        self.integ = np.zeros(2)
        self.t0: float | None = None
        self.q2_start = 0.0
        self.t_last: float | None = None
        self.gaps = 0
        self._apply([])
        # load the compiled kernel before the first sample
        controller_step(np.zeros(2), np.zeros(3), np.zeros(2), self.gains, self.rig.ts)
        self.pub = self.create_publisher(JointState, 'command', PIPELINE_QOS)
        self.create_subscription(JointState, 'joint_states', self._on_joints, PIPELINE_QOS,
                                 raw=True)

    def _profile(self, overrides: dict | None = None) -> Profile:
        v = {n: (overrides or {}).get(n, self.get_parameter(n).value) for n in PROFILE_PARAMS}
        return Profile(kind=v['profile'], center=v['center'], amplitude=v['amplitude'],
                       frequency=v['frequency'], ramp=v['ramp'], seed=int(v['seed']),
                       start=self.q2_start)

    def _validate(self, params):
        overrides = {p.name: p.value for p in params if p.name in PROFILE_PARAMS}
        if overrides:
            try:
                self._profile(overrides)
            except (ProfileError, TypeError) as exc:
                return refuse(str(exc))
        return accept()

    def _apply(self, params) -> None:
        self.profile = self._profile()
        self.q1_ref = q1_reference(self.rig, self.get_parameter('kvsa_reference').value)
        self.gains = ControllerGains(**{n: self.get_parameter(n).value
                                        for n in GAIN_PARAMS}).array()
        if any(p.name == 'stop' and p.value for p in params):
            self.integ[:] = 0.0

    def _bridge_gap(self, t: float) -> None:
        """Pause the profile over a gap in joint_states, or restart it after a long one."""
        last, self.t_last = self.t_last, t
        if last is None or self.t0 is None:
            return
        gap = t - last
        if gap <= self.get_parameter('stale_timeout').value:
            return
        self.gaps += 1
        if gap > self.get_parameter('restart_after').value:
            self.t0 = None
            self.integ[:] = 0.0
            self.get_logger().warn(f'joint_states resumed after {gap:.2f} s: profile restarted')
        else:
            self.t0 += gap - self.rig.ts
            self.get_logger().warn(f'joint_states resumed after {gap:.3f} s: profile paused '
                                   'over the gap, integrators held')

    def _on_joints(self, msg: bytes) -> None:
        read = read_or_warn(self, self.read, msg, 'joint_states')
        if read is None:
            return
        t, q = read
        if self.get_parameter('stop').value or not np.isfinite(q).all():
            u = np.zeros(2)
        else:
            self._bridge_gap(t)
            if self.t0 is None:
                # the ramp starts where q2 is (0 after homing), so a restart cannot jump
                self.t0 = t
                self.q2_start = float(q[1])
                self.profile = self._profile()
            q2, q2d = self.profile.evaluate(t - self.t0)
            ref = np.array([self.q1_ref, float(q2), float(q2d)])
            u = controller_step(self.integ, ref, q, self.gains, self.rig.ts)
        self.pub.publish(self.write.encode(t, u))


def main(args=None) -> None:
    spin_node(ControllerNode, args)


if __name__ == '__main__':
    main()
