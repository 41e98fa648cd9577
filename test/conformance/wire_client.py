"""A host for the link protocol written from docs/protocol.md alone (not from vss_ros's
codec): COBS + CRC-16/CCITT-FALSE framing, the frame layouts of section 3, every received
frame kept with its host arrival time (``time.monotonic``).

Sizes and layouts are the document's table; a frame that fails COBS, CRC or its length is
kept as ``Bad`` so a test can count it.
"""
from __future__ import annotations

import binascii
import os
import select
import struct
import termios
import threading
import time
import tty
from typing import NamedTuple

VERSION = 1
HELLO_REQUEST, CONFIG, ENABLE, HOME, COMMAND = 0x1, 0x2, 0x3, 0x4, 0x5
HELLO, CONFIG_ACK, SAMPLE, ERROR = 0x8, 0x9, 0xA, 0xB
BAD_FRAME, VERSION_ERR, BAD_CONFIG, NOT_READY, UNKNOWN_TYPE = 1, 2, 3, 4, 5
UNHOMED, HOMING, HOMED, FAILED = 0, 1, 2, 3
WATCHDOG, SATURATED, ENABLED = 0x04, 0x08, 0x10
LAYOUT = {HELLO_REQUEST: '<B', CONFIG: '<HHHH', ENABLE: '<B', HOME: '<', COMMAND: '<hh',
          HELLO: '<BBBBIffBHiii', CONFIG_ACK: '<HHHH', SAMPLE: '<IiiHBH', ERROR: '<BBH'}


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE, as the document names it for Python."""
    return binascii.crc_hqx(data, 0xFFFF)


def cobs_encode(data: bytes) -> bytes:
    out, block = bytearray(), bytearray()
    for b in data:
        if b == 0:
            out += bytes([len(block) + 1]) + block
            block.clear()
        else:
            block.append(b)
            if len(block) == 254:
                out += b'\xff' + block
                block.clear()
    return bytes(out + bytes([len(block) + 1]) + block)


def cobs_decode(data: bytes) -> bytes | None:
    out, i = bytearray(), 0
    while i < len(data):
        code = data[i]
        if code == 0 or i + code > len(data):
            return None
        out += data[i + 1:i + code]
        i += code
        if code < 255 and i < len(data):
            out.append(0)
    return bytes(out)


def frame(ftype: int, seq: int, payload: bytes = b'', version: int = VERSION,
          crc_ok: bool = True) -> bytes:
    raw = struct.pack('<BH', (version << 4) | ftype, seq & 0xFFFF) + payload
    crc = crc16(raw) ^ (0 if crc_ok else 0x5A5A)
    return cobs_encode(raw + struct.pack('<H', crc)) + b'\x00'


class Frame(NamedTuple):
    type: int
    seq: int
    fields: tuple
    arrival: float        # host monotonic time [s] the delimiter was read


class Bad(NamedTuple):
    raw: bytes
    arrival: float


def parse(enc: bytes, arrival: float) -> Frame | Bad:
    raw = cobs_decode(enc)
    if raw is None or len(raw) < 5 or crc16(raw[:-2]) != struct.unpack('<H', raw[-2:])[0]:
        return Bad(enc, arrival)
    ftype, seq = raw[0] & 0x0F, struct.unpack_from('<H', raw, 1)[0]
    fmt = LAYOUT.get(ftype)
    if raw[0] >> 4 != VERSION or fmt is None or struct.calcsize(fmt) != len(raw) - 5:
        return Bad(enc, arrival)
    return Frame(ftype, seq, struct.unpack(fmt, raw[3:-2]), arrival)


class Wire:
    """The host end of a device's pty: send frames, collect what comes back."""

    def __init__(self, path: str) -> None:
        self.fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        tty.setraw(self.fd)
        attrs = termios.tcgetattr(self.fd)
        attrs[4] = attrs[5] = termios.B115200
        termios.tcsetattr(self.fd, termios.TCSANOW, attrs)
        self.frames: list[Frame | Bad] = []
        self.raw_bytes = 0
        self.seq = 0
        self.cursor = 0
        self._cond = threading.Condition()
        self._send_lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        buf = bytearray()
        while not self._stop.is_set():
            r, _, _ = select.select([self.fd], [], [], 0.05)
            if not r:
                continue
            try:
                data = os.read(self.fd, 4096)
            except OSError:
                continue
            now = time.monotonic()
            self.raw_bytes += len(data)
            got = []
            for b in data:
                if b == 0:
                    if buf:
                        got.append(parse(bytes(buf), now))
                    buf.clear()
                else:
                    buf.append(b)
            if got:
                with self._cond:
                    self.frames += got
                    self._cond.notify_all()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        os.close(self.fd)

    # sending ---------------------------------------------------------------------------
    def write(self, data: bytes) -> float:
        """Write all of ``data``; returns the host time after the last byte left."""
        view = memoryview(data)
        while view:
            try:
                n = os.write(self.fd, view)
            except BlockingIOError:
                select.select([], [self.fd], [], 0.1)
                continue
            view = view[n:]
        return time.monotonic()

    def send(self, ftype: int, *fields, version: int = VERSION, crc_ok: bool = True,
             payload: bytes | None = None) -> tuple[int, float]:
        """One frame (its fields packed by the document's layout); (its seq, time sent)."""
        if payload is None:
            payload = struct.pack(LAYOUT[ftype], *fields)
        with self._send_lock:                  # one frame at a time, numbered in order
            seq = self.seq
            self.seq = (self.seq + 1) & 0xFFFF
            return seq, self.write(frame(ftype, seq, payload, version, crc_ok))

    # receiving -------------------------------------------------------------------------
    def mark(self) -> int:
        """From now on: ``expect`` and ``received`` look only at frames after this."""
        with self._cond:
            self.cursor = len(self.frames)
            return self.cursor

    def received(self, ftype: int | None = None, since: int | None = None) -> list:
        with self._cond:
            got = self.frames[self.cursor if since is None else since:]
        return [f for f in got if isinstance(f, Frame) and (ftype is None or f.type == ftype)]

    def expect(self, ftype: int, cond=lambda f: True, timeout: float = 2.0) -> Frame:
        """The first frame of ``ftype`` after the mark meeting ``cond``; AssertionError with
        what came instead after ``timeout`` [s]. Moves the mark past it."""
        end = time.monotonic() + timeout
        with self._cond:
            while True:
                for i in range(self.cursor, len(self.frames)):
                    f = self.frames[i]
                    if isinstance(f, Frame) and f.type == ftype and cond(f):
                        self.cursor = i + 1
                        return f
                left = end - time.monotonic()
                if left <= 0:
                    seen = [f[:3] if isinstance(f, Frame) else 'bad'
                            for f in self.frames[self.cursor:]][-8:]
                    raise AssertionError(f'no frame of type {ftype} within {timeout} s; last '
                                         f'seen: {seen}')
                self._cond.wait(left)

    def quiet(self, seconds: float) -> list:
        """Frames that arrive within ``seconds`` from now."""
        start = self.mark()
        time.sleep(seconds)
        return self.received(since=start)

    # a session -------------------------------------------------------------------------
    def hello(self, attempts: int = 8) -> Frame:
        for _ in range(attempts):
            self.mark()
            self.send(HELLO_REQUEST, VERSION)
            try:
                return self.expect(HELLO, timeout=0.5)
            except AssertionError:
                continue
        raise AssertionError('no HELLO')

    def config(self, scale1=1, scale2=16, watchdog_ms=80, rate=200) -> Frame:
        """CONFIG; its reply (CONFIG_ACK or ERROR about a CONFIG); the mark moves past it."""
        self.mark()
        self.send(CONFIG, scale1, scale2, watchdog_ms, rate)
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            with self._cond:
                for i in range(self.cursor, len(self.frames)):
                    f = self.frames[i]
                    if isinstance(f, Frame) and (f.type == CONFIG_ACK or f.type == ERROR
                                                 and f.fields[1] == CONFIG):
                        self.cursor = i + 1
                        return f
            time.sleep(0.005)
        raise AssertionError('no reply to CONFIG')

    def feed(self, seconds: float, every: float = 0.01, u=(0, 0)) -> tuple[int, float]:
        """COMMAND(u) every ``every`` s for ``seconds``; (seq, time sent) of the last."""
        end = time.monotonic() + seconds
        last = self.send(COMMAND, *u)
        while time.monotonic() < end:
            time.sleep(every)
            last = self.send(COMMAND, *u)
        return last


def dt_us(later: int, earlier: int) -> int:
    """Device-time difference [us] of two uint32 stamps (wrapping)."""
    return (later - earlier) & 0xFFFFFFFF
