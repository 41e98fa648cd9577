"""svf: state variable filter over r, q1, q2 -> ``svf`` (filtered values and derivatives 1..3).

Output: sensor_msgs/JointState, name = ``svf.SVF_NAMES`` (r, r_dot, r_ddot, r_dddot, q1, ...),
position = the values, stamped with the source sample's stamp. A gap in the joint_states
stamps is filled by holding the last input for the missing samples (as the offline replay
does), so the filter's timing stays on the sample grid (``svf.GridSvf``); after a gap
longer than the estimator's default ``disruption_gap`` (a watchdog trip, a re-home) it
restarts at rest on the first sample, as the estimator's own filter. ``wn`` and
``svf_damping`` are live.
"""
from __future__ import annotations

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState

from vss_ros.estimator import EstimatorConfig
from vss_ros.estimator.disruption import gap_slots
from vss_ros.nodes.common import (
    accept,
    declare_rig,
    double,
    PIPELINE_QOS,
    read_or_warn,
    refuse,
    spin_node,
)
from vss_ros.nodes.joint_state_cdr import JointStateDecoder, JointStateEncoder
from vss_ros.settings import BY_NAME, check
from vss_ros.svf import CHANNELS, flatten, GridSvf, StateVariableFilter, SVF_NAMES, SvfConfig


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
        self.grid = GridSvf(self.filter, restart_after=gap_slots(
            EstimatorConfig().disruption_gap, self.rig.ts))
        self.read = JointStateDecoder(CHANNELS)
        self.write = JointStateEncoder(SVF_NAMES)
        self.t0: float | None = None
        self.pub = self.create_publisher(JointState, 'svf', PIPELINE_QOS)
        self.create_subscription(JointState, 'joint_states', self._on_joints, PIPELINE_QOS,
                                 raw=True)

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

    def _on_joints(self, msg: bytes) -> None:
        read = read_or_warn(self, self.read, msg, 'joint_states')
        if read is None:
            return
        t, u = read
        if self.t0 is None:
            self.t0 = t
        k = int(round((t - self.t0) * self.rig.sample_rate))
        states = self.grid.step(k, u)
        if states is None:
            self.get_logger().warn(f'joint_states stamp {t:.6f} s is not after the last one; '
                                   'dropped', throttle_duration_sec=2.0)
            return
        self.pub.publish(self.write.encode(t, flatten(states)))


def main(args=None) -> None:
    spin_node(SvfNode, args)


if __name__ == '__main__':
    main()
