"""Where ROS messages meet arrays: the only module that builds or reads message fields."""
from __future__ import annotations

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
import numpy as np
from sensor_msgs.msg import JointState


def to_sec(stamp: Time) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


def to_stamp(t: float) -> Time:
    sec = int(np.floor(t))
    nsec = int(round((t - sec) * 1e9))
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    return Time(sec=sec, nanosec=nsec)


def joint_state(t: float, names, position=(), velocity=(), effort=()) -> JointState:
    msg = JointState()
    msg.header.stamp = to_stamp(t)
    msg.name = list(names)
    msg.position = [float(v) for v in position]
    msg.velocity = [float(v) for v in velocity]
    msg.effort = [float(v) for v in effort]
    return msg


class JointReader:
    """Pick named joints out of JointState fields, caching the index for a name list."""

    def __init__(self, wanted, field: str = 'position') -> None:
        self.wanted = tuple(wanted)
        self.field = field
        self._names: tuple | None = None
        self._idx: list[int] = []

    def __call__(self, msg: JointState) -> np.ndarray:
        names = tuple(msg.name)
        if names != self._names:
            missing = [n for n in self.wanted if n not in names]
            if missing:
                raise ValueError(f'JointState names {list(names)} lack {missing}')
            self._idx = [names.index(n) for n in self.wanted]
            self._names = names
        values = getattr(msg, self.field)
        if len(values) < len(names):
            raise ValueError(f'JointState has {len(values)} {self.field} values for '
                             f'{len(names)} names')
        return np.array([values[i] for i in self._idx], dtype=np.float64)


def status(name: str, level: bytes, message: str, values: dict) -> DiagnosticStatus:
    s = DiagnosticStatus()
    s.name = name
    s.level = level
    s.message = message
    s.hardware_id = 'vsaut2'
    s.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
    return s
