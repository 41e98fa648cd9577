"""The devices the conformance suite runs against, each fresh per test in a process of its
own behind a pty: the emulator (``vss device``) and the firmware's ELF in simavr
(firmware/sim/vss_sim). ``baud`` is the link rate each is built or started for."""
import os
from pathlib import Path
import subprocess
import sys
import time

import pytest

from .wire_client import Wire

ROOT = Path(__file__).resolve().parents[2]
DEVICES = ('emulator', 'firmware')


def firmware_elf(baud: int) -> Path:
    return ROOT / ('firmware/build-mega2560' + ('' if baud == 115200 else f'-{baud}')
                   + '/firmware.elf')


@pytest.fixture(scope='session')
def firmware_built():
    """The firmware (115200 and 1000000 baud) and the simavr harness, built once."""
    res = subprocess.run(['bash', 'scripts/firmware.sh'], cwd=ROOT, capture_output=True,
                         text=True, timeout=1200)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    res = subprocess.run(['make', '-s', '-C', 'firmware', 'VSS_BAUD=1000000'], cwd=ROOT,
                         capture_output=True, text=True, timeout=1200)
    assert res.returncode == 0 and firmware_elf(1000000).exists(), res.stderr[-2000:]


class Device:
    """One device process on a pty symlink; ``wire`` is the host end."""

    def __init__(self, kind: str, link: Path, baud: int = 115200) -> None:
        self.kind, self.link, self.baud = kind, link, baud
        self.log = Path(str(link) + '.log')
        if kind == 'emulator':
            cmd = [sys.executable, '-m', 'vss_ros.apps.cli', 'device', '--link', str(link),
                   '--baud', str(baud)]
        else:
            cmd = [str(ROOT / 'firmware/sim/vss_sim'), str(firmware_elf(baud)), '--link',
                   str(link)]
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        with open(self.log, 'w') as log:
            self.proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env)
        end = time.monotonic() + 30.0
        while not link.is_symlink() and time.monotonic() < end and self.proc.poll() is None:
            time.sleep(0.02)
        assert link.is_symlink(), self.log.read_text()
        if kind == 'emulator':            # its first line is printed once the pty is served
            while 'on /dev/' not in self.log.read_text() and time.monotonic() < end:
                time.sleep(0.02)
        self.wire = Wire(str(link))
        self.wire.hello(attempts=60)      # up and answering (the emulator's first start
        self.wire.frames.clear()          # compiles its plant)
        self.wire.cursor = 0

    def close(self) -> None:
        self.wire.close()
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


@pytest.fixture(params=DEVICES)
def kind(request):
    if request.param == 'firmware':
        request.getfixturevalue('firmware_built')
    return request.param


@pytest.fixture
def make_device(kind, tmp_path):
    made = []

    def make(baud=115200):
        d = Device(kind, tmp_path / f'dev{len(made)}', baud)
        made.append(d)
        return d
    yield make
    for d in made:
        d.close()


@pytest.fixture
def wire(make_device):
    """The host end of a fresh device at 115200 baud."""
    return make_device().wire
