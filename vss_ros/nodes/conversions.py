"""Where ROS message objects meet arrays (the JointState hot path skips objects altogether:
``joint_state_cdr``)."""
from __future__ import annotations

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from sensor_msgs.msg import JointState

from vss_ros.nodes.joint_state_cdr import stamp_parts


def to_sec(stamp: Time) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


def to_stamp(t: float) -> Time:
    sec, nsec = stamp_parts(t)
    return Time(sec=sec, nanosec=nsec)


def joint_state(t: float, names, position=(), velocity=(), effort=()) -> JointState:
    msg = JointState()
    msg.header.stamp = to_stamp(t)
    msg.name = list(names)
    msg.position = [float(v) for v in position]
    msg.velocity = [float(v) for v in velocity]
    msg.effort = [float(v) for v in effort]
    return msg


def status(name: str, level: bytes, message: str, values: dict) -> DiagnosticStatus:
    s = DiagnosticStatus()
    s.name = name
    s.level = level
    s.message = message
    s.hardware_id = 'vsaut2'
    s.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
    return s
