"""sensor_msgs/JointState on the wire (CDR, little-endian) without a Python message object.

The hot path of every node (a JointState in, a JointState out, up to 1 kHz) spent as much
time building and reading rclpy message objects as the filters spend computing: a
``JointState()`` with its name list and float conversions costs ~16 us to build and ~22 us
to convert from the wire, on this machine. Publishers and subscriptions in raw mode
(``publish(bytes)``, ``create_subscription(..., raw=True)``) exchange the serialized bytes;
this module writes and reads them directly. The type on the topic stays
``sensor_msgs/msg/JointState``: any ROS tool or node sees ordinary messages.

Layout (OMG CDR, XCDR1, as rmw_fastrtps writes it): a 4-byte encapsulation header, then the
fields in order, each aligned to its size relative to the end of the header; strings are a
uint32 length (with the terminating NUL) and the bytes; sequences a uint32 count and the
elements (a double sequence aligned to 8 only when it has elements).
"""
from __future__ import annotations

import math
import struct

import numpy as np

HEADER = b'\x00\x01\x00\x00'          # CDR little-endian, no options
FIELDS = ('position', 'velocity', 'effort')
_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')


class CdrError(ValueError):
    """The bytes are not a well-formed little-endian JointState."""


def _pad(n: int, align: int) -> int:
    return (-n) % align


def _string(s: str, offset: int) -> bytes:
    data = s.encode() + b'\x00'
    return b'\x00' * _pad(offset, 4) + _U32.pack(len(data)) + data


def stamp_parts(t: float) -> tuple[int, int]:
    """``t`` [s] as (sec, nanosec), nanosec in [0, 1e9)."""
    sec = math.floor(t)
    nsec = int(round((t - sec) * 1e9))
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    return int(sec), nsec


class JointStateEncoder:
    """Serialized JointState for a fixed list of names and the fields that carry values.

    ``encode(t, values)`` takes one array per field in ``fields`` (each as long as ``names``);
    the other fields go out empty. Everything but the stamp and the numbers is built once.
    """

    def __init__(self, names, fields=('position',), frame_id: str = '') -> None:
        unknown = set(fields) - set(FIELDS)
        if unknown:
            raise ValueError(f'JointState has no field {sorted(unknown)}; fields: {FIELDS}')
        self.n = len(names)
        body = bytearray(_string(frame_id, 8))          # after the 8-byte stamp
        body += b'\x00' * _pad(8 + len(body), 4) + _U32.pack(self.n)
        for name in names:
            body += _string(name, 8 + len(body))
        self._parts: list[tuple[bytes, bool]] = []      # (bytes before a field, has values)
        offset = 8 + len(body)
        prefix = bytes(body)
        for f in FIELDS:
            full = f in fields and self.n > 0
            count = b'\x00' * _pad(offset, 4)
            offset += len(count)
            count += _U32.pack(self.n if f in fields else 0)
            offset += 4
            if full:
                count += b'\x00' * _pad(offset, 8)
                offset += _pad(offset, 8)
                offset += 8 * self.n
            self._parts.append((count, full))
        self._prefix = prefix
        self._fields = tuple(f for f in FIELDS if f in fields)

    def encode(self, t: float, *values) -> bytes:
        if len(values) != len(self._fields):
            raise ValueError(f'expected {len(self._fields)} arrays ({self._fields})')
        out = [HEADER, _STAMP.pack(*stamp_parts(t)), self._prefix]
        it = iter(values)
        for count, full in self._parts:
            out.append(count)
            if full:
                v = np.asarray(next(it), dtype='<f8')
                if v.shape != (self.n,):
                    raise ValueError(f'{v.shape[0] if v.ndim else 1} values for {self.n} names')
                out.append(v.tobytes())
        return b''.join(out)


class JointStateDecoder:
    """Read the named joints of one field out of serialized JointStates.

    ``decode(data)`` returns (stamp [s], values in the order of ``wanted``); a message whose
    names lack one of ``wanted``, or whose field is shorter than its names, is a ValueError
    that says so (the subscriber warns and drops it, as for a message object).
    """

    def __init__(self, wanted, field: str = 'position') -> None:
        if field not in FIELDS:
            raise ValueError(f'JointState has no field {field!r}; fields: {FIELDS}')
        self.wanted = tuple(wanted)
        self.which = FIELDS.index(field)
        self.field = field
        self._names_block: bytes | None = None
        self._idx = np.zeros(0, dtype=np.intp)

    def decode(self, data: bytes) -> tuple[float, np.ndarray]:
        if len(data) < 24 or data[:2] != HEADER[:2]:
            raise CdrError('not a little-endian CDR JointState')
        try:
            sec, nsec = _STAMP.unpack_from(data, 4)
            off = 12
            (ln,) = _U32.unpack_from(data, off)        # frame_id
            off += 4 + ln
            start = off + _pad(off - 4, 4)
            off = start
            (n,) = _U32.unpack_from(data, off)
            off += 4
            for _ in range(n):
                off += _pad(off - 4, 4)
                (ln,) = _U32.unpack_from(data, off)
                off += 4 + ln
            block = data[start:off]
            if block != self._names_block:
                self._learn(block, n)
            values = None
            for i in range(3):
                off += _pad(off - 4, 4)
                (m,) = _U32.unpack_from(data, off)
                off += 4
                if m:
                    off += _pad(off - 4, 8)
                if i == self.which:
                    if m < n:
                        raise ValueError(f'JointState has {m} {self.field} values for {n} '
                                         'names')
                    values = np.frombuffer(data, '<f8', m, off)
                off += 8 * m
        except struct.error as exc:
            raise CdrError(f'truncated JointState: {exc}') from None
        if off > len(data):
            raise CdrError(f'truncated JointState: {len(data)} bytes, {off} needed')
        return sec + 1e-9 * nsec, values[self._idx]

    __call__ = decode

    def _learn(self, block: bytes, n: int) -> None:
        names = []
        off = 4
        for _ in range(n):
            off += _pad(off, 4)
            (ln,) = _U32.unpack_from(block, off)
            names.append(block[off + 4:off + 3 + ln].decode(errors='replace'))
            off += 4 + ln
        missing = [w for w in self.wanted if w not in names]
        if missing:
            raise ValueError(f'JointState names {names} lack {missing}')
        self._idx = np.array([names.index(w) for w in self.wanted], dtype=np.intp)
        self._names_block = block
