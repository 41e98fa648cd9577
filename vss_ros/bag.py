"""Rosbag2 recordings of the rig (README: nodes and topics), written and read with ``rosbags``:
no ROS runtime.

Topics (namespace ``/vsa``):
- ``/vsa/joint_states`` sensor_msgs/JointState, name [q1, q2, r], position (contract).
- ``/vsa/command`` sensor_msgs/JointState, name [q1, q2], velocity (contract).
- ``/vsa/ground_truth`` sensor_msgs/JointState (simulated recordings only): name = the truth
  quantities of ``vss_ros.output_model.GROUND_TRUTH_NAMES`` (the state's truth, the wall in
  effect); position = their values.
- ``/vsa/svf``, ``/vsa/estimate``: see the README.
Bag metadata ``custom_data`` holds ``vss_ros.rig`` (the rig file as JSON) and
``vss_ros.scenario`` (how a simulated recording was made).
"""
from __future__ import annotations

from dataclasses import dataclass
import json
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

from vss_ros.rig import Rig, rig_from_json

TOPIC_JOINTS = '/vsa/joint_states'
TOPIC_COMMAND = '/vsa/command'
TOPIC_TRUTH = '/vsa/ground_truth'
TOPIC_SVF = '/vsa/svf'
TOPIC_ESTIMATE = '/vsa/estimate'
JOINT_NAMES = ('q1', 'q2', 'r')
COMMAND_NAMES = ('q1', 'q2')
RIG_KEY = 'vss_ros.rig'
SCENARIO_KEY = 'vss_ros.scenario'
JOINT_STATE = 'sensor_msgs/msg/JointState'

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


class BagError(ValueError):
    """A recording that cannot be used as it is; the message says what to do."""


@dataclass
class BagData:
    """Contract signals of one recording on the rig's uniform sample grid.

    t (n,) [s]; y (n, 3) [r, q1, q2] with NaN rows where a sample is missing;
    u_t (m,), u (m, 2) command stamps and setpoints; truth: name -> (n,) array or None;
    rig: the rig stored in the bag (None if the bag has none); scenario: how a simulated
    recording was made (empty for rig recordings).
    """

    t: np.ndarray
    y: np.ndarray
    u_t: np.ndarray
    u: np.ndarray
    truth: dict | None
    rig: Rig | None
    scenario: dict
    path: Path

    @property
    def missing(self) -> int:
        return int(np.isnan(self.y).any(axis=1).sum())


def _stamp(t: float):
    sec = int(np.floor(t))
    nsec = int(round((t - sec) * 1e9))
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    return TYPESTORE.types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nsec)


def joint_state(t: float, names, position=(), velocity=(), effort=(), frame: str = ''):
    """A rosbags JointState message (not an rclpy one)."""
    T = TYPESTORE.types
    header = T['std_msgs/msg/Header'](stamp=_stamp(t), frame_id=frame)
    return T[JOINT_STATE](header=header, name=list(names),
                          position=np.ascontiguousarray(position, dtype=np.float64),
                          velocity=np.ascontiguousarray(velocity, dtype=np.float64),
                          effort=np.ascontiguousarray(effort, dtype=np.float64))


class BagWriter:
    """Write JointState topics to a new rosbag2 (MCAP by default)."""

    def __init__(self, path: str | Path, rig: Rig, scenario: dict | None = None,
                 storage: str = 'mcap') -> None:
        plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f'{self.path} exists already; rosbag2 bags are never overwritten: '
                           'choose another --out or delete it')
        self.writer = Writer(self.path, version=9, storage_plugin=plugin)
        self.writer.set_custom_data(RIG_KEY, rig.to_json())
        self.writer.set_custom_data(SCENARIO_KEY, json.dumps(scenario or {}))
        self.writer.open()
        self.connections: dict[str, object] = {}

    def write(self, topic: str, t: float, msg, log_time: float | None = None) -> None:
        """Write ``msg``; the bag's log time is ``log_time`` (default: ``t``) [s]."""
        conn = self.connections.get(topic)
        if conn is None:
            conn = self.writer.add_connection(topic, JOINT_STATE, typestore=TYPESTORE)
            self.connections[topic] = conn
        self.writer.write(conn, int(round((t if log_time is None else log_time) * 1e9)),
                          TYPESTORE.serialize_cdr(msg, JOINT_STATE))

    def write_raw(self, topic: str, msgtype: str, t_ns: int, data: bytes) -> None:
        conn = self.connections.get(topic)
        if conn is None:
            conn = self.writer.add_connection(topic, msgtype, typestore=TYPESTORE)
            self.connections[topic] = conn
        self.writer.write(conn, t_ns, data)

    def close(self) -> None:
        self.writer.close()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def write_recording(path: str | Path, rig: Rig, rec, progress=None,
                    with_truth: bool = True) -> Path:
    """Write a simulated ``plant.Recording`` with the contract topics (and the truth).

    ``with_truth=False`` writes only what a rig recording holds: no ground truth topic and
    no scenario metadata (what the tests of the analysis use, so it cannot peek).
    """
    from vss_ros.output_model import GROUND_TRUTH_NAMES
    # the wall in effect at each sample: one wall, or a schedule [{t, stiffness, ...}, ...]
    steps = rec.meta.get('wall', {})
    steps = steps if isinstance(steps, list) else [{'t': 0.0, **steps}]
    walls = np.full((rec.t.shape[0], 3), np.nan)
    for st in steps:
        walls[rec.t - rec.t[0] >= st.get('t', 0.0) - 1e-12] = [
            st.get('stiffness', np.nan), st.get('damping', np.nan), st.get('rest', np.nan)]
    with BagWriter(path, rig, rec.meta if with_truth else {}) as w:
        for k in range(rec.t.shape[0]):
            tk = float(rec.t[k])
            if not np.isnan(rec.y[k]).any():
                y = rec.y[k]
                w.write(TOPIC_JOINTS, tk, joint_state(tk, JOINT_NAMES, (y[1], y[2], y[0])))
            w.write(TOPIC_COMMAND, float(rec.u_t[k]),
                    joint_state(float(rec.u_t[k]), COMMAND_NAMES, velocity=rec.u[k]))
            if with_truth and rec.truth is not None:
                w.write(TOPIC_TRUTH, tk,
                        joint_state(tk, GROUND_TRUTH_NAMES, (*rec.truth[k], *walls[k])))
            if progress is not None:
                progress(1)
    return Path(path)


def _t(msg) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def _index(names, wanted, topic):
    try:
        return [list(names).index(n) for n in wanted]
    except ValueError:
        raise BagError(f'{topic} messages name the joints {list(names)}, but {list(wanted)} '
                       'are required (README: nodes and topics): record with the vss_ros '
                       'bridge or plant node, or rename the joints') from None


def _recording_rig(path: Path, rig: Rig | None, bag_rig: Rig | None, check_rig: bool) -> Rig:
    """The rig to read the bag with: the user's, checked against the one the bag stores."""
    if rig is None:
        if bag_rig is None:
            raise BagError(f'bag {path} stores no rig: pass --rig with the rig file it was '
                           'recorded with')
        return bag_rig
    if check_rig and bag_rig is not None:
        diff = rig.mismatch(bag_rig)
        if diff:
            raise BagError(f'bag {path} was recorded on rig {bag_rig.name!r}, which differs '
                           f'from the rig file {rig.name!r} in: ' + '; '.join(diff)
                           + '. Pass --rig with the rig file of this recording (or '
                           '--ignore-rig-mismatch if the difference is intended)')
    return rig


def _messages(reader) -> dict[str, list]:
    """The joint samples (t, [r, q1, q2]), commands (t, [u1, u2]) and ground truth (t, names,
    positions, efforts) of an open reader, in the bag's order."""
    data: dict[str, list] = {TOPIC_JOINTS: [], TOPIC_COMMAND: [], TOPIC_TRUTH: []}
    idx_cache: dict = {}
    conns = [c for c in reader.connections if c.topic in data]
    for conn, _ts, raw in reader.messages(connections=conns):
        msg = reader.deserialize(raw, conn.msgtype)
        topic = conn.topic
        if topic == TOPIC_JOINTS:
            key = (topic, tuple(msg.name))
            if key not in idx_cache:
                idx_cache[key] = _index(msg.name, ('r', 'q1', 'q2'), topic)
            if len(msg.position) < len(msg.name):
                raise BagError(f'{topic} message at t={_t(msg):.6f} s has fewer positions '
                               'than names')
            data[topic].append((_t(msg), msg.position[idx_cache[key]]))
        elif topic == TOPIC_COMMAND:
            key = (topic, tuple(msg.name))
            if key not in idx_cache:
                idx_cache[key] = _index(msg.name, COMMAND_NAMES, topic)
            data[topic].append((_t(msg), msg.velocity[idx_cache[key]]))
        else:
            data[topic].append((_t(msg), list(msg.name), np.array(msg.position),
                                np.array(msg.effort)))
    return data


def _sample_grid(path: Path, joints: list, rig: Rig):
    """(tj, yj, slot): the joint samples' stamps, readings and slots on the rig's grid,
    checked (enough samples, increasing stamps, the rig's rate, one sample a slot)."""
    if len(joints) < 10:
        raise BagError(f'bag {path} has only {len(joints)} {TOPIC_JOINTS} messages; at least '
                       '10 are needed')
    tj = np.array([j[0] for j in joints])
    yj = np.array([j[1] for j in joints])
    bad = np.flatnonzero(np.diff(tj) <= 0.0)
    if bad.size:
        i = int(bad[0]) + 1
        raise BagError(f'{TOPIC_JOINTS} stamps are not increasing at message {i} '
                       f'(t={tj[i]:.6f} s after {tj[i - 1]:.6f} s): the bag mixes runs or '
                       'clocks; re-record, or split it into bags with monotonic stamps')
    dt = float(np.median(np.diff(tj)))
    if abs(dt * rig.sample_rate - 1.0) > 0.05:
        raise BagError(f'{TOPIC_JOINTS} in {path} is sampled at {1.0 / dt:.1f} Hz but the rig '
                       f'file says rig.sample_rate = {rig.sample_rate} Hz: a bag from another '
                       'rig? Pass --rig with the matching rig file')
    slot = np.rint((tj - tj[0]) * rig.sample_rate).astype(np.int64)
    if np.any(np.diff(slot) <= 0):
        raise BagError(f'{TOPIC_JOINTS} stamps in {path} are not on a regular '
                       f'{rig.sample_rate} Hz grid (two samples share a slot)')
    return tj, yj, slot


def read_recording(path: str | Path, rig: Rig | None = None, *,
                   check_rig: bool = True) -> BagData:
    """Read a rig recording; ``rig`` is the rig file given by the user.

    Raises ``BagError`` for a bag missing a contract topic, with stamps that go backwards,
    sampled at another rate than the rig file says, or recorded on another rig (when the
    bag stores its rig and ``check_rig``).
    """
    path = Path(path)
    if not path.exists():
        raise BagError(f'bag {path} does not exist')
    try:
        reader = AnyReader([path], default_typestore=TYPESTORE)
        reader.open()
    except Exception as exc:  # rosbags raises several unrelated types for bad bags
        raise BagError(f'{path} is not a readable rosbag2 bag: {exc}') from None
    try:
        topics = {c.topic for c in reader.connections}
        for need in (TOPIC_JOINTS, TOPIC_COMMAND):
            if need not in topics:
                raise BagError(f'bag {path} has no {need} topic (it has: '
                               f'{", ".join(sorted(topics)) or "none"}); a rig recording needs '
                               f'{TOPIC_JOINTS} and {TOPIC_COMMAND} (README: nodes and topics): '
                               'record both')
        custom = {}
        for r in getattr(reader, 'readers', []):
            meta = getattr(getattr(r, 'storage', None), 'metadata', None)
            custom.update(getattr(meta, 'custom', None) or {})
        bag_rig = rig_from_json(custom[RIG_KEY]) if RIG_KEY in custom else None
        scenario = json.loads(custom.get(SCENARIO_KEY, '{}') or '{}')
        rig = _recording_rig(path, rig, bag_rig, check_rig)
        data = _messages(reader)
    finally:
        reader.close()
    tj, yj, slot = _sample_grid(path, data[TOPIC_JOINTS], rig)
    n = int(slot[-1]) + 1
    t = tj[0] + np.arange(n) / rig.sample_rate
    y = np.full((n, 3), np.nan)
    y[slot] = yj
    cmds = data[TOPIC_COMMAND]
    if not cmds:
        raise BagError(f'bag {path} has no {TOPIC_COMMAND} messages')
    u_t = np.array([c[0] for c in cmds])
    u = np.array([c[1] for c in cmds])
    order = np.argsort(u_t, kind='stable')
    u_t, u = u_t[order], u[order]
    if not (np.isfinite(u).all() and np.isfinite(yj).all()):
        raise BagError(f'bag {path} contains NaN or infinite joint positions or commands')
    truth = None
    if data[TOPIC_TRUTH]:
        names = data[TOPIC_TRUTH][0][1]
        tt = np.array([m[0] for m in data[TOPIC_TRUTH]])
        vals = np.array([m[2] for m in data[TOPIC_TRUTH]])
        tslot = np.clip(np.rint((tt - tj[0]) * rig.sample_rate).astype(np.int64), 0, n - 1)
        truth = {}
        for i, name in enumerate(names):
            col = np.full(n, np.nan)
            col[tslot] = vals[:, i]
            truth[name] = col
    return BagData(t=t, y=y, u_t=u_t, u=u, truth=truth, rig=bag_rig, scenario=scenario,
                   path=path)
