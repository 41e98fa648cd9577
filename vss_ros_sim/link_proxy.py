"""A fault-injecting serial link between a device's port and a pty of its own.

``LinkProxy(device_port)`` opens the device's port as a client, exposes a new
pseudo-terminal (``proxy.port``, or a symlink ``link``) for the bridge, and forwards bytes
both ways frame by frame (split at the 0x00 delimiter), applying ``Faults``: frame loss,
single-bit corruption, duplication, reordering (a frame held back behind the next), bit
flips of single bytes (a noisy line: any byte, delimiters too), and stalls in which nothing
passes either way. Faults can be changed while it runs.
"""
from __future__ import annotations

from dataclasses import dataclass
import os
from pathlib import Path
import select
import threading
import time
import tty

import numpy as np

from vss_ros_sim.device import open_pty


@dataclass(frozen=True)
class Faults:
    loss: float = 0.0        # probability a frame is dropped
    corrupt: float = 0.0     # probability one bit of a frame is flipped
    duplicate: float = 0.0   # probability a frame is sent twice
    reorder: float = 0.0     # probability a frame is held back behind the next one
    flip: float = 0.0        # probability each byte passed on has one bit flipped


class _Direction:
    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.buf = bytearray()
        self.held: bytes | None = None
        self.frames = 0
        self.dropped = 0
        self.last_at: float | None = None   # [s, monotonic] bytes last taken in
        self.max_gap = 0.0                  # [s] longest wait between two such (a stall)

    def process(self, data: bytes, faults: Faults) -> bytes:
        now = time.monotonic()
        if self.last_at is not None:
            self.max_gap = max(self.max_gap, now - self.last_at)
        self.last_at = now
        self.buf += data
        out = bytearray()
        while True:
            i = self.buf.find(0)
            if i < 0:
                break
            frame = bytes(self.buf[:i + 1])
            del self.buf[:i + 1]
            self.frames += 1
            rng = self.rng
            if rng.random() < faults.loss:
                self.dropped += 1
                continue
            if rng.random() < faults.corrupt and len(frame) > 1:
                b = bytearray(frame)
                j = int(rng.integers(0, len(b) - 1))
                b[j] ^= 1 << int(rng.integers(0, 8))
                frame = bytes(b)
            copies = 2 if rng.random() < faults.duplicate else 1
            if self.held is None and rng.random() < faults.reorder:
                self.held = frame
                continue
            out += frame * copies
            if self.held is not None:
                out += self.held
                self.held = None
        if faults.flip > 0.0 and out:
            hit = np.flatnonzero(self.rng.random(len(out)) < faults.flip)
            for j in hit:
                out[j] ^= 1 << int(self.rng.integers(0, 8))
        return bytes(out)


class LinkProxy:
    """Forward between ``device_port`` and a new pty, injecting ``faults``."""

    def __init__(self, device_port: str, link: str | Path | None = None,
                 faults: Faults | None = None, seed: int = 0) -> None:
        self.faults = faults or Faults()
        self.device_port = device_port
        self.dev = self._open_device()
        if self.dev is None:
            raise FileNotFoundError(f'cannot open the device port {device_port}')
        self.master, self.slave, self.port, self.link = open_pty(link)
        rng = np.random.default_rng(seed)
        self.up = _Direction(rng)      # bridge -> device
        self.down = _Direction(rng)    # device -> bridge
        self._stall_until = 0.0
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, name='vss-link-proxy', daemon=True)
        self.thread.start()

    @property
    def path(self) -> str:
        return str(self.link) if self.link is not None else self.port

    def stall(self, seconds: float) -> None:
        """Nothing passes either way for ``seconds`` (bytes sent meanwhile are lost)."""
        self._stall_until = time.monotonic() + seconds

    def _open_device(self) -> int | None:
        try:
            fd = os.open(self.device_port, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        except OSError:
            return None
        tty.setraw(fd)
        return fd

    def _run(self) -> None:
        while not self._stop.is_set():
            if self.dev is None:                   # the device was unplugged: wait for it
                time.sleep(0.05)
                self.dev = self._open_device()
                continue
            r, _, _ = select.select([self.dev, self.master], [], [], 0.05)
            for fd in r:
                try:
                    data = os.read(fd, 4096)
                except OSError:
                    data = b''
                if not data:
                    if fd == self.dev:
                        os.close(self.dev)
                        self.dev = None
                        break
                    continue
                if time.monotonic() < self._stall_until:
                    continue
                if fd == self.dev:
                    out, dest = self.down.process(data, self.faults), self.master
                else:
                    out, dest = self.up.process(data, self.faults), self.dev
                try:
                    if dest is not None:
                        os.write(dest, out)
                except OSError:
                    pass

    def close(self) -> None:
        self._stop.set()
        self.thread.join(timeout=2.0)
        for fd in (self.dev, self.master, self.slave):
            if fd is None:
                continue
            try:
                os.close(fd)
            except OSError:
                pass
        if self.link is not None and self.link.is_symlink():
            self.link.unlink()
