"""plant_sim: the simulated rig, interchangeable with the serial bridge (same topics, rig file).

Subscribes ``command`` (sensor_msgs/JointState, velocity of q1, q2), publishes
``joint_states`` at the rig sample rate (encoder readings, stamped with the simulated sample
time) and ``ground_truth``. A command acts ``rig.command_delay`` after its stamp. Simulated
time runs ``rate_factor`` times real time from 0 s; with ``publish_clock`` it is also
published on ``/clock`` for nodes with ``use_sim_time``.
"""
from __future__ import annotations

import math
import time

import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from vss_ros.controller import q1_reference
from vss_ros.effects import CATALOGUE, EffectError, Effects, EXTRA, field_name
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
)
from vss_ros.nodes.conversions import to_stamp
from vss_ros.nodes.joint_state_cdr import JointStateDecoder, JointStateEncoder
from vss_ros.output_model import GROUND_TRUTH_NAMES
from vss_ros_sim.plant import Plant, Wall

# parameter -> Effects field: effects.<field>, one per cause
EFFECT_PARAMS = {f'effects.{field_name(c)}': field_name(c) for c in {**CATALOGUE, **EXTRA}}
SPRING_LIMIT = field_name('spring_saturation')
JOINTS = ('q1', 'q2', 'r')


class PlantSimNode(Node):
    """The plant simulation stepped in (scaled) real time."""

    def __init__(self, **kwargs) -> None:
        super().__init__('plant_sim', namespace=kwargs.pop('namespace', '/vsa'), **kwargs)
        self.rig = declare_rig(self)
        self.declare_parameter('wall_stiffness', 1000.0,
                               double('wall stiffness Kw', 'N/m', 0.0, 1e6))
        self.declare_parameter('wall_damping', 2.0, double('wall damping Dw', 'N s/m', 0.0, 1e5))
        self.declare_parameter('wall_rest', self.rig.wall_rest,
                               double('where the wall really is: rest position xw0 of its '
                                      'contact point (the rig file says where it should be)',
                                      'm', -1.0, 1.0))
        self.declare_parameter('initial_kvsa', 400.0,
                               double('zero-deflection stiffness at start', 'Nm/rad', 1.0, 900.0,
                                      read_only=True))
        self.declare_parameter('rate_factor', 1.0,
                               double('simulated seconds per wall-clock second', '-', 0.01,
                                      100.0, read_only=True))
        self.declare_parameter('publish_clock', False, boolean('publish /clock'))
        self.declare_parameter('drop_rate', 0.0,
                               double('fraction of joint_states lost (drop-outs)', '-', 0.0, 0.9))
        self.declare_parameter('seed', 0)
        self.declare_parameter('wait_for_subscribers', 0,
                               integer('joint_states subscribers to wait for before the first '
                                       'sample', 0, 100))
        self.declare_parameter('start_delay', 0.0,
                               double('wall-clock wait before the first sample (lets the '
                                      'subscribers connect)', 's', 0.0, 60.0, read_only=True))
        defaults = Effects()
        for pname, fname in EFFECT_PARAMS.items():
            d = getattr(defaults, fname)
            self.declare_parameter(pname, -1.0 if math.isinf(d) else float(d),
                                   double(f'plant effect {pname[8:]} (docs/model.md §1.7; -1: off '
                                          'for '
                                          f'{SPRING_LIMIT})', 'SI', -1.0, 1e6))
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(self._apply)
        self.plant = Plant(self.rig, wall=self._wall(), effects=self._effects(),
                           q1=q1_reference(self.rig, self.get_parameter('initial_kvsa').value))
        self.rng = np.random.default_rng(self.get_parameter('seed').value)
        self.commands: list[tuple[float, np.ndarray]] = []
        self.read_cmd = JointStateDecoder(('q1', 'q2'), 'velocity')
        self.write_joints = JointStateEncoder(JOINTS)
        self.write_truth = JointStateEncoder(GROUND_TRUTH_NAMES)
        self.pub_joints = self.create_publisher(JointState, 'joint_states',
                                                PIPELINE_QOS)
        self.pub_truth = self.create_publisher(JointState, 'ground_truth', 10)
        self.pub_clock = self.create_publisher(Clock, '/clock', QoSProfile(depth=10))
        self.create_subscription(JointState, 'command', self._on_command, PIPELINE_QOS,
                                 raw=True)
        self.k = 0
        self.bad_commands = 0
        factor = self.factor = self.get_parameter('rate_factor').value
        self.start_at = time.monotonic() + self.get_parameter('start_delay').value
        self.timer = self.create_timer(self.rig.ts / factor, self._tick)
        self.get_logger().info(f'plant_sim: rig {self.rig.name} at {self.rig.sample_rate:g} Hz, '
                               f'{factor:g}x real time, effects {self.plant.effects.active()}')

    # parameters -----------------------------------------------------------------------
    def _wall(self) -> Wall:
        return Wall(self.get_parameter('wall_stiffness').value,
                    self.get_parameter('wall_damping').value,
                    self.get_parameter('wall_rest').value)

    def _effects(self, overrides: dict | None = None) -> Effects:
        values = {}
        for pname, fname in EFFECT_PARAMS.items():
            v = (overrides or {}).get(pname, self.get_parameter(pname).value)
            values[fname] = math.inf if (fname == SPRING_LIMIT and v < 0) else float(v)
        return Effects(**values)

    def _validate(self, params):
        overrides = {p.name: p.value for p in params if p.name in EFFECT_PARAMS}
        if overrides:
            try:
                self._effects(overrides)
            except EffectError as exc:
                return refuse(str(exc))
        return accept()

    def _apply(self, params) -> None:
        names = {p.name for p in params}
        if names & {'wall_stiffness', 'wall_damping', 'wall_rest'}:
            self.plant.set_wall(self._wall())
        if names & set(EFFECT_PARAMS):
            self.plant.set_effects(self._effects())

    # data -------------------------------------------------------------------------------
    def _on_command(self, msg: bytes) -> None:
        read = read_or_warn(self, self.read_cmd, msg, 'command')
        if read is None:
            self.bad_commands += 1
            return
        t, u = read
        if not np.isfinite(u).all():
            self.bad_commands += 1
            self.get_logger().warn('ignored a NaN/inf command; the drives keep the last one',
                                   throttle_duration_sec=2.0)
            return
        self.commands.append((t, u))

    def _effective(self, t: float) -> np.ndarray:
        """The setpoint in effect at simulated time t: last command stamped <= t - delay."""
        u = np.zeros(2)
        edge = t - self.rig.command_delay + 1e-9
        keep = 0
        for i, (stamp, cmd) in enumerate(self.commands):
            if stamp <= edge:
                u = cmd
                keep = i
            else:
                break
        del self.commands[:keep]  # the newest applied command stays as the hold value
        return u

    def _tick(self) -> None:
        """Produce every sample that is due by the wall clock (timers drift and jitter).

        Sample k is due at ``start + k Ts / rate_factor``; a late timer catches up with a
        short burst (at most 10 samples) instead of letting simulated time fall behind.
        """
        now = time.monotonic()
        if self.k == 0 and (self.pub_joints.get_subscription_count()
                            < self.get_parameter('wait_for_subscribers').value):
            self.start_at = now + self.get_parameter('start_delay').value
            return
        if now < self.start_at:
            return
        due = int((now - self.start_at) * self.factor / self.rig.ts) + 1
        if due - self.k > 10:  # far behind (a stall): resynchronise instead of bursting
            self.start_at = now - self.k * self.rig.ts / self.factor
            due = self.k + 1
        while self.k < due:
            self._sample()

    def _sample(self) -> None:
        t = self.k * self.rig.ts
        y = self.plant.measure()
        if self.k == 0 or self.rng.random() >= self.get_parameter('drop_rate').value:
            self.pub_joints.publish(self.write_joints.encode(t, y[[1, 2, 0]]))
        if self.pub_truth.get_subscription_count():     # nobody listening: not built
            self.pub_truth.publish(self.write_truth.encode(
                t, np.concatenate([self.plant.truth(), self.plant.wall.array(self.rig)])))
        if self.get_parameter('publish_clock').value:
            self.pub_clock.publish(Clock(clock=to_stamp(t)))
        dt = self.plant.dt
        cmds = np.array([self._effective(t + j * dt) for j in range(self.plant.sub)])
        self.plant.advance(cmds)
        self.k += 1


def main(args=None) -> None:
    spin_node(PlantSimNode, args)


if __name__ == '__main__':
    main()
