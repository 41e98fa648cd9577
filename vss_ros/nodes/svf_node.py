"""svf: state variable filter over r, q1, q2 -> ``svf`` (filtered values and derivatives 1..3).

Output: sensor_msgs/JointState, name = ``svf.SVF_NAMES`` (r, r_dot, r_ddot, r_dddot, q1, ...),
position = the values, stamped with the source sample's stamp. A gap in the joint_states
stamps is filled by holding the last input for the missing samples (as the offline replay
does), so the filter's timing stays on the sample grid. ``wn`` and ``svf_damping`` are live.
"""
from __future__ import annotations

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState

from vss_ros.nodes.common import (
    accept,
    declare_rig,
    double,
    PIPELINE_QOS,
    read_or_warn,
    refuse,
    spin_node,
)
from vss_ros.nodes.conversions import joint_state, JointReader, to_sec
from vss_ros.pipeline import SvfConfig
from vss_ros.settings import BY_NAME, check
from vss_ros.svf import CHANNELS, flatten, StateVariableFilter, SVF_NAMES


class SvfNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('svf', namespace=kwargs.pop('namespace', '/vsa'), **kwargs)
        self.rig = declare_rig(self)
        d = SvfConfig()
        for name, default in (('wn', d.wn), ('svf_damping', d.a)):
            p = BY_NAME[name]
            self.declare_parameter(name, float(default),
                                   double(p.description, p.unit, p.low, p.high))
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)
        self.filter = StateVariableFilter(self.get_parameter('wn').value,
                                          self.get_parameter('svf_damping').value,
                                          self.rig.ts, channels=len(CHANNELS))
        self.filter.step(np.zeros(len(CHANNELS)))   # load the compiled kernel before data
        self.filter.reset()
        self.read = JointReader(CHANNELS)
        self.last_t: float | None = None
        self.last_u: np.ndarray | None = None
        self.filled = 0
        self.pub = self.create_publisher(JointState, 'svf', PIPELINE_QOS)
        self.create_subscription(JointState, 'joint_states', self._on_joints,
                                 PIPELINE_QOS)

    def _validate(self, params):
        for p in params:
            if p.name in ('wn', 'svf_damping'):
                reason = check(p.name, p.value)
                if reason:
                    return refuse(reason)
        return accept()

    def _apply(self, params) -> None:
        if any(p.name in ('wn', 'svf_damping') for p in params):
            self.filter.retune(self.get_parameter('wn').value,
                               self.get_parameter('svf_damping').value)
            self.get_logger().info(f'SVF retuned: Wn = {self.filter.wn:g} rad/s, '
                                   f'a = {self.filter.a:g}')

    def _on_joints(self, msg: JointState) -> None:
        t = to_sec(msg.header.stamp)
        u = read_or_warn(self, self.read, msg, 'joint_states')
        if u is None:
            return
        if self.last_t is not None:
            gap = int(round((t - self.last_t) * self.rig.sample_rate))
            if gap <= 0:
                self.get_logger().warn(f'joint_states stamp {t:.6f} s is not after '
                                       f'{self.last_t:.6f} s; dropped', throttle_duration_sec=2.0)
                return
            for _ in range(gap - 1):  # missing samples: hold the last input
                self.filter.step(self.last_u)
                self.filled += 1
        if not np.isfinite(u).all():
            u = self.last_u if self.last_u is not None else np.zeros(len(CHANNELS))
        states = self.filter.step(u)
        self.last_t, self.last_u = t, u
        self.pub.publish(joint_state(t, SVF_NAMES, flatten(states)))


def main(args=None) -> None:
    spin_node(SvfNode, args)


if __name__ == '__main__':
    main()
