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


# called with one line when ``read_recording`` had to recover a bag (the command-line tools
# print it); None: the note is only in ``BagData.recovery``
on_recovery = None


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
    recovery: str = ''      # for a bag read by recovery: what was recovered and lost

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
    """Write JointState topics to a new rosbag2 (MCAP by default).

    An MCAP bag survives its writer being killed: ``metadata.yaml`` is written at once and
    kept in step, and ``flush()`` (at least every ``FLUSH_EVERY`` s of log time) closes the
    pending chunk into the file, so ``recover_bag`` reads all but the last moments.
    """

    def __init__(self, path: str | Path, rig: Rig, scenario: dict | None = None,
                 storage: str = 'mcap', flush_every: float | None = None) -> None:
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
        self.mcap = plugin is StoragePlugin.MCAP
        self.flush_every = flush_every      # [s] of log time; None: only at close
        self._flushed_ns = None
        if flush_every is not None:
            self.flush()

    def write(self, topic: str, t: float, msg, log_time: float | None = None) -> None:
        """Write ``msg``; the bag's log time is ``log_time`` (default: ``t``) [s]."""
        conn = self.connections.get(topic)
        if conn is None:
            conn = self.writer.add_connection(topic, JOINT_STATE, typestore=TYPESTORE)
            self.connections[topic] = conn
        t_ns = int(round((t if log_time is None else log_time) * 1e9))
        self.writer.write(conn, t_ns, TYPESTORE.serialize_cdr(msg, JOINT_STATE))
        self._maybe_flush(t_ns)

    def write_raw(self, topic: str, msgtype: str, t_ns: int, data: bytes) -> None:
        conn = self.connections.get(topic)
        if conn is None:
            conn = self.writer.add_connection(topic, msgtype, typestore=TYPESTORE)
            self.connections[topic] = conn
        self.writer.write(conn, t_ns, data)
        self._maybe_flush(t_ns)

    def _maybe_flush(self, t_ns: int) -> None:
        if self.flush_every is None:
            return
        if self._flushed_ns is None:
            self._flushed_ns = t_ns
        elif t_ns - self._flushed_ns >= self.flush_every * 1e9:
            self._flushed_ns = t_ns
            self.flush()

    def flush(self) -> None:
        """Put everything written so far into the file (a chunk) and metadata.yaml."""
        if not self.mcap or self.writer.storage is None:
            return
        storage = self.writer.storage
        if storage.chunk.bio.tell():
            storage.close_chunk()
        storage.bio.flush()
        meta = self.writer.metapath
        tmp = meta.with_suffix('.yaml.tmp')
        tmp.write_text(_metadata_text(self.writer), 'utf8')
        tmp.replace(meta)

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


def _messages(items) -> dict[str, list]:
    """The joint samples (t, [r, q1, q2]), commands (t, [u1, u2]) and ground truth (t, names,
    positions, efforts) of (topic, message) pairs in the bag's order."""
    data: dict[str, list] = {TOPIC_JOINTS: [], TOPIC_COMMAND: [], TOPIC_TRUTH: []}
    idx_cache: dict = {}
    for topic, msg in items:
        if topic not in data:
            continue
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
    recovery = ''
    try:
        items, topics, custom = _read_whole(path)
    except Exception as exc:  # noqa: BLE001 - rosbags raises many types for bad bags
        why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        try:
            good, custom, recovery = recover_bag(path)
        except BagError as rexc:
            raise BagError(f'{path} is not a readable rosbag2 bag ({why}) and {rexc}') from None
        recovery = f'{path}: {why}: ' + recovery
        if on_recovery is not None:
            on_recovery(recovery)
        topics = {m[0] for m in good}
        items = [(m[0], TYPESTORE.deserialize_cdr(m[3], m[1])) for m in good]
    for need in (TOPIC_JOINTS, TOPIC_COMMAND):
        if need not in topics:
            raise BagError(f'bag {path} has no {need} topic (it has: '
                           f'{", ".join(sorted(topics)) or "none"}); a rig recording needs '
                           f'{TOPIC_JOINTS} and {TOPIC_COMMAND} (README: nodes and topics): '
                           'record both')
    bag_rig = rig_from_json(custom[RIG_KEY]) if RIG_KEY in custom else None
    scenario = json.loads(custom.get(SCENARIO_KEY, '{}') or '{}')
    rig = _recording_rig(path, rig, bag_rig, check_rig)
    data = _messages(items)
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
                   path=path, recovery=recovery)


def _read_whole(path: Path):
    """(topic, message) pairs, topics and custom data of a sound bag, read with rosbags;
    any exception of rosbags for a bag it cannot read whole."""
    reader = AnyReader([path], default_typestore=TYPESTORE)
    reader.open()
    try:
        custom = {}
        for r in getattr(reader, 'readers', []):
            meta = getattr(getattr(r, 'storage', None), 'metadata', None)
            custom.update(getattr(meta, 'custom', None) or {})
        topics = {c.topic for c in reader.connections}
        conns = [c for c in reader.connections
                 if c.topic in (TOPIC_JOINTS, TOPIC_COMMAND, TOPIC_TRUTH)]
        items = [(c.topic, reader.deserialize(raw, c.msgtype))
                 for c, _ts, raw in reader.messages(connections=conns)]
    finally:
        reader.close()
    return items, topics, custom


# recovery of unfinished and damaged bags -----------------------------------------------------
_MCAP_MAGIC = b'\x89MCAP0\r\n'
FLUSH_EVERY = 0.25      # [s] of log time between the recorder's chunk flushes


def _metadata_text(writer: Writer) -> str:
    """The ``metadata.yaml`` that rosbags' writer would write at close, for the messages
    written so far (kept in step while recording, so a killed recorder leaves one)."""
    from io import StringIO

    from rosbags.rosbag2.metadata import dump_qos_v9
    from ruamel.yaml import YAML
    start = writer.min_timestamp if writer.counts else 0
    duration = max(0, writer.max_timestamp - start) if writer.counts else 0
    count = sum(writer.counts.values())
    name = writer.storage.path.name
    info = {
        'version': writer.version, 'storage_identifier': 'mcap',
        'relative_file_paths': [name], 'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start}, 'message_count': count,
        'topics_with_message_count': [
            {'topic_metadata': {'name': c.topic, 'type': c.msgtype,
                                'serialization_format': 'cdr',
                                'offered_qos_profiles': dump_qos_v9([]),
                                'type_description_hash': c.digest},
             'message_count': writer.counts[c.id]} for c in writer.connections],
        'compression_format': '', 'compression_mode': '',
        'files': [{'path': name, 'starting_time': {'nanoseconds_since_epoch': start},
                   'duration': {'nanoseconds': duration}, 'message_count': count}],
        'custom_data': writer.custom_data or None, 'ros_distro': 'rosbags'}
    yaml = YAML(typ='safe')
    yaml.default_flow_style = False
    out = StringIO()
    yaml.dump({'rosbag2_bagfile_information': info}, out)
    return out.getvalue()


@dataclass
class Recovered:
    """What a scan of an MCAP file from its start found: ``messages`` (topic, msgtype, log
    time [ns], CDR bytes) in file order; ``complete`` if it ended in a valid footer;
    ``damage``: where and what stopped or skipped the scan (empty for a sound file)."""

    messages: list
    complete: bool
    damage: list
    size: int


def _u64(b: bytes, i: int) -> int:
    return int.from_bytes(b[i:i + 8], 'little')


def _u32(b: bytes, i: int) -> int:
    return int.from_bytes(b[i:i + 4], 'little')


def _string(b: bytes, i: int) -> tuple[str, int]:
    n = _u32(b, i)
    if i + 4 + n > len(b):
        raise ValueError('string beyond its record')
    return b[i + 4:i + 4 + n].decode(), i + 4 + n


def _records(buf: bytes, pos: int, end: int, sink, schemas, channels) -> int:
    """Parse MCAP records in ``buf[pos:end]``; returns where parsing stopped (``end`` when
    all were whole). ValueError for a record that cannot be one."""
    while pos < end:
        if pos + 9 > end:
            return pos
        op, n = buf[pos], _u64(buf, pos + 1)
        body_at = pos + 9
        if body_at + n > end:                # cut short: the rest is not there, but the
            if op == 0x06:                   # whole records of an uncompressed chunk are
                _partial_chunk(buf[body_at:end], sink, schemas, channels)
            return pos
        body = buf[body_at:body_at + n]
        if op == 0x03:                       # schema
            sid = int.from_bytes(body[:2], 'little')
            name, _ = _string(body, 2)
            schemas[sid] = name
        elif op == 0x04:                     # channel
            cid, sid = int.from_bytes(body[:2], 'little'), int.from_bytes(body[2:4], 'little')
            topic, _ = _string(body, 4)
            if sid not in schemas:
                raise ValueError(f'channel {topic} names an unknown schema {sid}')
            channels[cid] = (topic, schemas[sid])
        elif op == 0x05:                     # message
            cid = int.from_bytes(body[:2], 'little')
            if cid not in channels:
                raise ValueError(f'message of an unknown channel {cid}')
            sink.append((*channels[cid], _u64(body, 6), bytes(body[22:])))
        elif op == 0x06:                     # chunk
            usize = _u64(body, 16)
            comp, i = _string(body, 28)
            csize = _u64(body, i)
            data = body[i + 8:i + 8 + csize]
            if len(data) != csize:
                raise ValueError('chunk data beyond its record')
            if comp:
                from rosbags.rosbag2.storage_mcap import decompress
                data = decompress(data, comp, usize, 0)
            if len(data) != usize:
                raise ValueError('chunk size mismatch')
            got: list = []
            if _records(data, 0, len(data), got, schemas, channels) != len(data):
                raise ValueError('chunk records cut short')
            sink += got
        elif op == 0x02:                     # footer: the end
            return -1
        elif op == 0 or op > 0x0F:
            raise ValueError(f'no MCAP record (opcode 0x{op:02X})')
        pos = body_at + n
    return pos


def _partial_chunk(body: bytes, sink, schemas, channels) -> None:
    """The whole records at the start of a cut, uncompressed chunk."""
    try:
        comp, i = _string(body, 28)
        if comp:
            return
        data = body[i + 8:]
        _records(data, 0, len(data), sink, schemas, channels)
    except Exception:  # noqa: BLE001 - what parsed is kept, the rest is lost
        return


def scan_mcap(path: Path) -> Recovered:
    """Every message that can be read from the start of an MCAP file, also one whose writer
    was killed (no summary, no footer) or that was cut or damaged: a damaged chunk is
    skipped and the scan resumes at the next chunk that parses."""
    buf = Path(path).read_bytes()
    if buf[:8] != _MCAP_MAGIC:
        return Recovered([], False, ['no MCAP file magic at the start'], len(buf))
    msgs: list = []
    damage: list = []
    schemas: dict = {}
    channels: dict = {}
    pos = 8
    while pos < len(buf):
        try:
            got: list = []
            stop = _records(buf, pos, len(buf), got, schemas, channels)
            msgs += got
            if stop == -1:
                return Recovered(msgs, True, damage, len(buf))
            if stop < len(buf):
                nxt = _next_chunk(buf, stop + 1, schemas, channels)
                damage.append(f'cut short at byte {stop} of {len(buf)}'
                              + (f' (a damaged length); resumed at byte {nxt}' if nxt else ''))
                if nxt is not None:
                    pos = nxt
                    continue
            return Recovered(msgs, False, damage, len(buf))
        except Exception as exc:  # noqa: BLE001 - any parse failure is damage here
            # keep what parsed before the bad record, then find the next chunk that parses
            good, bad_at = _salvage(buf, pos, schemas, channels, msgs)
            nxt = _next_chunk(buf, bad_at + 1, schemas, channels)
            damage.append(f'damaged record at byte {bad_at} ({exc}); '
                          + (f'resumed at byte {nxt}' if nxt is not None else 'nothing after'))
            if nxt is None:
                return Recovered(msgs, False, damage, len(buf))
            pos = nxt
    return Recovered(msgs, False, damage, len(buf))


def _salvage(buf, pos, schemas, channels, msgs) -> tuple[bool, int]:
    """Parse record by record from ``pos`` up to the first bad one; (True, its offset)."""
    while pos < len(buf):
        n = _u64(buf, pos + 1) if pos + 9 <= len(buf) else 0
        got: list = []
        try:
            if _records(buf, pos, min(pos + 9 + n, len(buf)), got, schemas, channels) != \
                    pos + 9 + n:
                return True, pos
        except Exception:  # noqa: BLE001 - any parse failure marks the bad record
            return True, pos
        msgs += got
        pos += 9 + n
    return True, pos


def _next_chunk(buf, start, schemas, channels) -> int | None:
    at = start
    while True:
        at = buf.find(b'\x06', at)
        if at < 0 or at + 9 > len(buf):
            return None
        n = _u64(buf, at + 1)
        if 0 < n <= len(buf) - at - 9:
            try:
                if _records(buf, at, at + 9 + n, [], dict(schemas), dict(channels)) == at + 9 + n:
                    return at
            except Exception:  # noqa: BLE001 - not a chunk here: look further
                pass
        at += 1


def _bag_metadata(path: Path) -> dict:
    """``metadata.yaml``'s bag information ({} when absent or unreadable)."""
    from ruamel.yaml import YAML
    try:
        meta = YAML(typ='safe').load((path / 'metadata.yaml').read_text())
        return dict(meta['rosbag2_bagfile_information'])
    except Exception:  # noqa: BLE001 - a missing or damaged metadata file: nothing known
        return {}


def recover_bag(path: str | Path) -> tuple[list, dict, str]:
    """Read what can be read of a bag directory whose MCAP has no index or is damaged:
    (messages (topic, msgtype, log ns, CDR), custom data, a one-line account of what was
    recovered and what was lost). BagError if nothing can be recovered."""
    path = Path(path)
    meta = _bag_metadata(path)
    files = sorted(path.glob('*.mcap')) if path.is_dir() else [path]
    if not files:
        raise BagError(f'{path} holds no .mcap file: not a rosbag2 MCAP bag')
    messages: list = []
    damage: list = []
    complete = True
    for f in files:
        rec = scan_mcap(f)
        messages += rec.messages
        damage += [f'{f.name}: {d}' for d in rec.damage]
        complete &= rec.complete
    good = []
    bad = 0
    for m in messages:
        try:
            TYPESTORE.deserialize_cdr(m[3], m[1])
            good.append(m)
        except Exception:  # noqa: BLE001 - a damaged message is skipped and counted
            bad += 1
    if not good:
        raise BagError(f'{path}: no readable message in it ({"; ".join(damage) or "empty"}); '
                       'nothing to recover')
    t = np.array([m[2] for m in good]) * 1e-9
    n_joint = sum(m[0] == TOPIC_JOINTS for m in good)
    note = (f'{"damaged" if damage or bad else "unfinished"} bag: recovered {len(good)} '
            f'messages ({n_joint} samples) over {t.max() - t.min():.2f} s')
    lost = []
    if bad:
        lost.append(f'{bad} damaged messages skipped')
    want = meta.get('message_count')
    if isinstance(want, int) and want > len(good):
        dur = meta.get('duration', {}).get('nanoseconds', 0) * 1e-9
        lost.append(f'{want - len(good)} of the {want} messages its metadata counts '
                    f'({dur:.2f} s recorded)')
    if not complete:
        lost.append('whatever came after the last flush (the recorder flushes every '
                    f'{FLUSH_EVERY:g} s)' if not damage else '; '.join(damage))
    note += '; lost: ' + ('; '.join(lost) if lost else 'nothing')
    note += '. `vss bag repair` writes a complete copy'
    return good, dict(meta.get('custom_data') or {}), note


def repair_bag(path: str | Path, out: str | Path | None = None) -> tuple[Path, str]:
    """Write a complete bag (MCAP, index and metadata) with every message that can be read
    from ``path``; ``out`` defaults to ``PATH_repaired``. Returns (out, what was recovered
    and lost). BagError if ``out`` exists or nothing can be read."""
    path = Path(path)
    if not path.exists():
        raise BagError(f'bag {path} does not exist')
    out = Path(out) if out is not None else path.with_name(path.name + '_repaired')
    if out.exists():
        raise BagError(f'{out} exists already: give another output path or delete it')
    good, custom, note = recover_bag(path)
    writer = Writer(out, version=9, storage_plugin=StoragePlugin.MCAP)
    for key, value in custom.items():
        writer.set_custom_data(key, value)
    writer.open()
    conns: dict = {}
    for topic, msgtype, t_ns, raw in good:
        conn = conns.get(topic)
        if conn is None:
            conn = conns[topic] = writer.add_connection(topic, msgtype, typestore=TYPESTORE)
        writer.write(conn, t_ns, raw)
    writer.close()
    return out, note
