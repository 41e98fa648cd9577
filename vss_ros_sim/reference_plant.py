"""A second rig simulation, written from docs/model.md §1 alone, to check the estimator against a
generator it was not built with.

It shares no code with ``vss_ros_sim.plant`` or ``vss_ros``: the rig is read from the rig
file's YAML directly, the dynamics are docs/model.md §1.1-1.4 integrated by scipy's DOP853 to
a tight tolerance (no fixed step, no numba), the encoders are docs/model.md §1.5's, and the bag
is written with ``rosbags`` directly on the contract topics (README: nodes and topics; no rig or
scenario metadata, as a recording made by someone else would be). What it takes as given where
docs/model.md is silent is the plainest reading: the drives follow the velocity setpoint
exactly, ``command_delay`` after it was sent (no lag, unlike ``plant``'s
``drive_time_constant``); the belt is a massless node (``Kb (q2 - q2s) = tau_s``); the wall
is Kelvin-Voigt, pull only.

States ``[r, r_dot, q1, q2]``; the wall may change at given times (``walls``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
from scipy.integrate import solve_ivp
import yaml

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
JOINT_STATE = 'sensor_msgs/msg/JointState'


@dataclass(frozen=True)
class ReferenceWall:
    """A Kelvin-Voigt wall from time ``t`` [s] on: Kw [N/m], Dw [N s/m], rest [m]."""

    stiffness: float
    damping: float
    rest: float
    t: float = 0.0


@dataclass
class ReferenceRecording:
    """Samples at t (n,) [s]: readings (n, 3) [r, q1, q2], the true state (n, 4)
    [r, r_dot, q1, q2], setpoints u (n, 2) [u1, u2] sent at t."""

    t: np.ndarray
    readings: np.ndarray
    state: np.ndarray
    u: np.ndarray
    walls: list[ReferenceWall] = field(default_factory=list)


def wall_at(walls: list[ReferenceWall], t: float) -> ReferenceWall:
    """The wall in effect at time ``t`` [s] (``walls`` sorted by their start)."""
    current = walls[0]
    for wl in walls:
        if wl.t <= t + 1e-12:
            current = wl
    return current


def read_rig_yaml(path: str | Path) -> dict[str, float]:
    """The ``rig.`` keys of a rig file (docs/model.md §1.6) as a plain dict."""
    doc = yaml.safe_load(Path(path).read_text())
    return dict(doc['/**']['ros__parameters']['rig'])


def pivot_for(rig: dict, kvsa: float) -> float:
    """The pivot position q1 [m] whose zero-deflection stiffness is ``kvsa`` [Nm/rad]
    (docs/model.md §1.1: K0 = 2 k l^2 ((l - q1) / q1)^2)."""
    k, lp = rig['spring_stiffness'], rig['pivot_travel']
    return lp / (1.0 + math.sqrt(kvsa / (2.0 * k * lp * lp)))


def _node(rig: dict, k0: float, q2: float, r: float, guess: float) -> float:
    """The lever-side angle q2s [rad] of the massless belt node: Kb (q2 - q2s) =
    (K0 / 2) sin(2 (q2s - r)), by Newton from ``guess``."""
    kb = rig['belt_stiffness']
    s = guess
    for _ in range(50):
        f = kb * (q2 - s) - 0.5 * k0 * math.sin(2.0 * (s - r))
        df = -kb - k0 * math.cos(2.0 * (s - r))
        step = f / df
        s -= step
        if abs(step) < 1e-15:
            break
    return s


def simulate_reference(rig: dict, t_end: float, walls: list[ReferenceWall], *,
                       kvsa: float = 400.0, q2_mean: float = 0.06, q2_amplitude: float = 0.05,
                       frequencies: tuple[float, ...] = (0.5,), bits: int | None = None,
                       rate: float | None = None) -> ReferenceRecording:
    """The rig pressing a wall, its motor 2 swept open-loop.

    q2's setpoint velocity is that of ``q2_mean - q2_amplitude / len(frequencies) *
    sum(cos(2 pi f t))`` [rad], starting at rest out of contact; q1 is held at the pivot of
    ``kvsa`` [Nm/rad]. ``bits`` and ``rate`` [Hz] override the rig file's output encoder and
    sample rate."""
    bits = bits or int(rig['output_encoder_bits'])
    rate = rate or float(rig['sample_rate'])
    ts, delay = 1.0 / rate, float(rig['command_delay'])
    L, J, dvsa = rig['lever_length'], rig['output_inertia'], rig['output_damping']
    k, lp = rig['spring_stiffness'], rig['pivot_travel']
    steps = (2.0 * math.pi / 2 ** bits, rig['q1_resolution'], rig['q2_resolution'])
    n = int(round(t_end * rate)) + 1
    t = np.arange(n) * ts
    w = 2.0 * math.pi * np.asarray(frequencies)
    amp = q2_amplitude / len(frequencies)
    u = np.zeros((n, 2))
    u[:, 1] = amp * (w[None, :] * np.sin(w[None, :] * t[:, None])).sum(axis=1)
    walls = sorted(walls, key=lambda wl: wl.t)
    q1 = pivot_for(rig, kvsa)
    x = np.array([q2_mean - amp * len(frequencies), 0.0, q1, q2_mean - amp * len(frequencies)])
    node = [x[3]]

    def rhs(_tt, s, v1, v2, wl):
        r, rd, q1_, q2 = s
        k0 = 2.0 * k * lp * lp * ((lp - q1_) / q1_) ** 2
        node[0] = _node(rig, k0, q2, r, node[0])
        tau_s = 0.5 * k0 * math.sin(2.0 * (node[0] - r))
        delta = r * L - wl.rest
        force = max(wl.stiffness * delta + wl.damping * L * rd, 0.0) if delta > 0.0 else 0.0
        return [rd, (tau_s - dvsa * rd - force * L) / J, v1, v2]

    state = np.zeros((n, 4))
    state[0] = x
    for i in range(n - 1):
        # over [t_i, t_i+1) the drives follow the setpoint sent `delay` before (held between
        # samples); split where that setpoint changes and where the wall does
        cuts = {t[i], t[i + 1]}
        for j in range(i - int(math.ceil(delay * rate)) - 1, i + 2):
            tc = j * ts + delay
            if t[i] < tc < t[i + 1]:
                cuts.add(tc)
        for wl in walls:
            if t[i] < wl.t < t[i + 1]:
                cuts.add(wl.t)
        cuts = sorted(cuts)
        for a, b in zip(cuts[:-1], cuts[1:]):
            j = int(math.floor((0.5 * (a + b) - delay) / ts + 1e-9))
            v = u[j] if j >= 0 else np.zeros(2)
            sol = solve_ivp(rhs, (a, b), x, method='DOP853', rtol=1e-10, atol=1e-13,
                            args=(v[0], v[1], wall_at(walls, 0.5 * (a + b))))
            x = sol.y[:, -1]
        state[i + 1] = x
    readings = np.stack([steps[c] * np.floor(state[:, idx] / steps[c] + 0.5)
                         for c, idx in ((0, 0), (1, 2), (2, 3))], axis=1)
    return ReferenceRecording(t=t, readings=readings, state=state, u=u, walls=walls)


def _joint_state(t: float, names, position=(), velocity=()):
    cls = TYPESTORE.types[JOINT_STATE]
    header_cls = TYPESTORE.types['std_msgs/msg/Header']
    time_cls = TYPESTORE.types['builtin_interfaces/msg/Time']
    ns = int(round(t * 1e9))
    return cls(header=header_cls(stamp=time_cls(sec=ns // 10 ** 9, nanosec=ns % 10 ** 9),
                                 frame_id=''),
               name=list(names), position=np.asarray(position, dtype=np.float64),
               velocity=np.asarray(velocity, dtype=np.float64),
               effort=np.zeros(0, dtype=np.float64))


def write_reference_bag(path: str | Path, rec: ReferenceRecording, t0: float = 1.7e9) -> None:
    """The recording as a rosbag2 (MCAP) on the contract topics (README: nodes and topics),
    stamped from ``t0`` [s] (a wall-clock time, as a rig's bridge stamps)."""
    with Writer(Path(path), version=9, storage_plugin=StoragePlugin.MCAP) as w:
        joints = w.add_connection('/vsa/joint_states', JOINT_STATE, typestore=TYPESTORE)
        command = w.add_connection('/vsa/command', JOINT_STATE, typestore=TYPESTORE)
        for k, tk in enumerate(rec.t):
            stamp = t0 + float(tk)
            ns = int(round(stamp * 1e9))
            r, q1, q2 = rec.readings[k]
            msg = _joint_state(stamp, ('q1', 'q2', 'r'), position=(q1, q2, r))
            w.write(joints, ns, TYPESTORE.serialize_cdr(msg, JOINT_STATE))
            msg = _joint_state(stamp, ('q1', 'q2'), velocity=rec.u[k])
            w.write(command, ns, TYPESTORE.serialize_cdr(msg, JOINT_STATE))
