"""The serial link protocol between the host (bridge node) and the rig's Arduino (codec only).

Byte for byte in ``docs/protocol.md``. A frame before framing is::

    byte 0      version (high nibble) | type (low nibble)
    bytes 1-2   sequence number, uint16 little-endian (the sender's counter)
    bytes 3..   payload (fixed length per type, little-endian fields)
    last 2      CRC-16/CCITT-FALSE of everything before it, little-endian

It is COBS-encoded and followed by one 0x00 delimiter. CRC-16/CCITT-FALSE: polynomial
0x1021, initial value 0xFFFF, no reflection, no final XOR; ``crc16(b'123456789') == 0x29B1``.

Setpoints travel as int16 in units of ``scale`` motor encoder counts per second; the device
multiplies back in 32 bit. Both sides clamp, never wrap (``encode_setpoint``,
``device_setpoint``). Pure Python: no I/O, no logging, no rclpy, no pyserial.
"""
from __future__ import annotations

import binascii
import enum
import math
import struct
from typing import NamedTuple, Union

from cobs import cobs

PROTOCOL_VERSION = 1
MAX_FRAME = 64          # longest encoded frame [bytes], delimiter excluded
INT16_MAX = 32767


class ProtocolError(ValueError):
    """A frame or value the protocol does not allow; the message says what and why."""


class VersionMismatch(ProtocolError):
    """The other side speaks another protocol version."""

    def __init__(self, theirs: int, ours: int = PROTOCOL_VERSION, frame_type: int = 0) -> None:
        self.theirs, self.ours, self.frame_type = theirs, ours, frame_type
        super().__init__(f'the device speaks link protocol version {theirs}, this host speaks '
                         f'version {ours}: flash the firmware of this vss_ros release '
                         f'(firmware/) or install the vss_ros release that matches the device')


class UnknownType(ProtocolError):
    """A valid frame (COBS, CRC, version) of a type this protocol does not define."""

    def __init__(self, frame_type: int) -> None:
        self.frame_type = frame_type
        super().__init__(f'unknown frame type 0x{frame_type:X}')


class FrameType(enum.IntEnum):
    # host -> device
    HELLO_REQUEST = 0x1
    CONFIG = 0x2
    ENABLE = 0x3
    HOME = 0x4
    COMMAND = 0x5
    # device -> host
    HELLO = 0x8
    CONFIG_ACK = 0x9
    SAMPLE = 0xA
    ERROR = 0xB


class Homing(enum.IntEnum):
    """The device's homing state (status bits 0-1)."""

    UNHOMED = 0
    HOMING = 1
    HOMED = 2
    FAILED = 3


class Status(enum.IntFlag):
    """Status bits of a sample (bits 0-1 are the homing state)."""

    HOMING_MASK = 0x03
    WATCHDOG = 0x04     # the device watchdog tripped; latched until ENABLE(1)
    SATURATED = 0x08    # a setpoint was clamped since the previous sample
    ENABLED = 0x10      # drives enabled


class ErrorCode(enum.IntEnum):
    BAD_FRAME = 1       # COBS, CRC or length error in a received frame; detail = count
    VERSION = 2         # frame of another protocol version; detail = that version
    BAD_CONFIG = 3      # configuration out of range; detail = index of the bad field
    NOT_READY = 4       # motion refused: not enabled, watchdog latched or not homed
    UNKNOWN_TYPE = 5    # a type the receiver does not take; the ERROR's type field names it


class HelloRequest(NamedTuple):
    protocol_version: int = PROTOCOL_VERSION


class Config(NamedTuple):
    scale1: int             # counts/s per setpoint LSB, motor 1
    scale2: int             # counts/s per setpoint LSB, motor 2
    watchdog_ms: int        # motors stop this long after the last valid command
    sample_rate: int        # [Hz]


class ConfigAck(NamedTuple):
    scale1: int
    scale2: int
    watchdog_ms: int
    sample_rate: int


class Enable(NamedTuple):
    enable: int             # 1: enable (clears a latched watchdog), 0: disable


class Home(NamedTuple):
    pass


class Command(NamedTuple):
    u1: int                 # int16, scale1 counts/s per LSB
    u2: int                 # int16, scale2 counts/s per LSB


class Hello(NamedTuple):
    protocol_version: int
    firmware_major: int
    firmware_minor: int
    firmware_patch: int
    device_id: int          # uint32
    q1_counts_per_m: float  # float32
    q2_counts_per_rad: float
    r_bits: int             # absolute output encoder resolution [bit]
    sample_rate: int        # default sample rate [Hz]
    max_rate1: int          # drive limits [counts/s] the device clamps to
    max_rate2: int
    q1_home: int            # q1 count at the homing reference


class Sample(NamedTuple):
    time_us: int            # device time of the sample [us], uint32, wraps
    q1: int                 # motor 1 counts, int32
    q2: int                 # motor 2 counts, int32
    r_raw: int              # absolute output encoder reading, 0 .. 2**r_bits - 1
    status: int             # Status bits
    last_command: int       # sequence number of the last command applied (uint16)

    @property
    def homing(self) -> Homing:
        return Homing(self.status & Status.HOMING_MASK)


class Error(NamedTuple):
    code: int
    frame_type: int
    detail: int


Body = Union[HelloRequest, Config, ConfigAck, Enable, Home, Command, Hello, Sample, Error]

_LAYOUT: dict[FrameType, tuple[type, struct.Struct]] = {
    FrameType.HELLO_REQUEST: (HelloRequest, struct.Struct('<B')),
    FrameType.CONFIG: (Config, struct.Struct('<HHHH')),
    FrameType.ENABLE: (Enable, struct.Struct('<B')),
    FrameType.HOME: (Home, struct.Struct('<')),
    FrameType.COMMAND: (Command, struct.Struct('<hh')),
    FrameType.HELLO: (Hello, struct.Struct('<BBBBIffBHiii')),
    FrameType.CONFIG_ACK: (ConfigAck, struct.Struct('<HHHH')),
    FrameType.SAMPLE: (Sample, struct.Struct('<IiiHBH')),
    FrameType.ERROR: (Error, struct.Struct('<BBH')),
}
_TYPE_OF = {cls: t for t, (cls, _s) in _LAYOUT.items()}
_HEADER = struct.Struct('<BH')
_CRC = struct.Struct('<H')


class Packet(NamedTuple):
    """A decoded frame: the sender's sequence number and the typed body."""

    seq: int
    body: Body


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, not reflected, no final XOR)."""
    return binascii.crc_hqx(data, 0xFFFF)


def encode(body: Body, seq: int) -> bytes:
    """One frame on the wire: COBS(header + payload + CRC) + 0x00."""
    ftype = _TYPE_OF.get(type(body))
    if ftype is None:
        raise ProtocolError(f'{type(body).__name__} is not a frame of the link protocol')
    if not 0 <= seq <= 0xFFFF:
        raise ProtocolError(f'sequence number {seq} is outside 0..65535')
    try:
        payload = _LAYOUT[ftype][1].pack(*body)
    except struct.error as exc:
        raise ProtocolError(f'{ftype.name} field out of range: {exc} ({body})') from None
    raw = _HEADER.pack((PROTOCOL_VERSION << 4) | ftype, seq) + payload
    return cobs.encode(raw + _CRC.pack(crc16(raw))) + b'\x00'


def decode_frame(data: bytes) -> Packet:
    """Decode one COBS-encoded frame without its delimiter; ProtocolError if invalid."""
    if len(data) > MAX_FRAME:
        raise ProtocolError(f'frame of {len(data)} bytes is longer than {MAX_FRAME}')
    try:
        raw = cobs.decode(data)
    except cobs.DecodeError as exc:
        raise ProtocolError(f'bad COBS framing: {exc}') from None
    if len(raw) < _HEADER.size + _CRC.size:
        raise ProtocolError(f'frame of {len(raw)} bytes is shorter than header + CRC')
    body, (crc,) = raw[:-2], _CRC.unpack(raw[-2:])
    if crc16(body) != crc:
        raise ProtocolError(f'CRC mismatch: frame says 0x{crc:04X}, computed '
                            f'0x{crc16(body):04X}')
    vt, seq = _HEADER.unpack_from(body)
    version, t = vt >> 4, vt & 0x0F
    if version != PROTOCOL_VERSION:
        raise VersionMismatch(version, frame_type=t)
    try:
        ftype = FrameType(t)
    except ValueError:
        raise UnknownType(t) from None
    cls, layout = _LAYOUT[ftype]
    payload = body[_HEADER.size:]
    if len(payload) != layout.size:
        raise ProtocolError(f'{ftype.name} payload of {len(payload)} bytes, expected '
                            f'{layout.size}')
    return Packet(seq, cls(*layout.unpack(payload)))


class FrameDecoder:
    """Incremental decoder: feed any chunks of the byte stream, get frames in order.

    ``feed`` returns a list of ``Packet`` and ``ProtocolError`` items in stream order; an
    invalid frame costs only itself (decoding resumes at the next 0x00). Bytes beyond
    ``MAX_FRAME`` without a delimiter are dropped as one overlong-frame error.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self._overlong = False

    def feed(self, data: bytes) -> list[Packet | ProtocolError]:
        out: list[Packet | ProtocolError] = []
        start = 0
        while True:
            end = data.find(b'\x00', start)
            if end < 0:
                self._append(data[start:])
                return out
            self._append(data[start:end])
            start = end + 1
            if self._overlong:
                out.append(ProtocolError(f'frame longer than {MAX_FRAME} bytes dropped'))
            elif self._buf:
                try:
                    out.append(decode_frame(bytes(self._buf)))
                except ProtocolError as exc:
                    out.append(exc)
            self._buf.clear()
            self._overlong = False

    def _append(self, chunk: bytes) -> None:
        if self._overlong:
            return
        self._buf += chunk
        if len(self._buf) > MAX_FRAME:
            self._buf.clear()
            self._overlong = True


# setpoint scaling --------------------------------------------------------------------------
def encode_setpoint(u: float, unit_per_count: float, scale: int) -> tuple[int, bool]:
    """Host side: a velocity setpoint [unit/s] -> int16 in ``scale`` counts/s per LSB.

    Returns ``(value, clamped)``. Finite values outside the int16 range are clamped (never
    wrapped); NaN and inf are refused with ProtocolError, since they are never a setpoint.
    """
    if not math.isfinite(u):
        raise ProtocolError(f'setpoint {u!r} is not a finite number; refused')
    n = round(u / (unit_per_count * scale))
    if n > INT16_MAX:
        return INT16_MAX, True
    if n < -INT16_MAX:
        return -INT16_MAX, True
    return int(n), False


def device_setpoint(n: int, scale: int, max_rate: int) -> tuple[int, bool]:
    """Device side: int16 setpoint -> counts/s in 32 bit, clamped to the drive limit."""
    v = n * scale
    if v > max_rate:
        return max_rate, True
    if v < -max_rate:
        return -max_rate, True
    return v, False


def setpoint_range(unit_per_count: float, scale: int) -> tuple[float, float]:
    """(resolution, range) [unit/s] of a setpoint channel with this scale."""
    lsb = unit_per_count * scale
    return lsb, lsb * INT16_MAX


def frame_type(body: Body) -> int:
    """The frame type number (section 3) of a body."""
    return int(_TYPE_OF[type(body)])


def frame_size(body: Body) -> int:
    """Bytes on the wire for this frame (delimiter included)."""
    return len(encode(body, 0))
