"""The firmware: built for the atmega2560 with the AVR toolchain, its portable logic
unit-tested on the host against the golden frames the Python codec is tested with."""
from pathlib import Path
import re
import subprocess

import pytest

ROOT = Path(__file__).resolve().parent.parent
pytestmark = [pytest.mark.device, pytest.mark.slow]


@pytest.fixture(scope='module')
def built():
    res = subprocess.run(['bash', 'scripts/firmware.sh'], cwd=ROOT, capture_output=True,
                         text=True, timeout=1200)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    return res.stdout


def test_builds_for_the_mega_and_fits(built):
    m = re.search(r'flash (\d+) of 262144 bytes .*RAM (\d+) of 8192 bytes', built)
    assert m, built
    flash, ram = int(m.group(1)), int(m.group(2))
    assert 1000 < flash < 64 * 1024 and 100 < ram < 4096
    elf = ROOT / 'firmware/build-mega2560/firmware.elf'
    head = elf.read_bytes()[:20]
    assert head[:4] == b'\x7fELF' and int.from_bytes(head[18:20], 'little') == 83  # EM_AVR


def test_host_unit_tests_against_the_shared_vectors(built):
    m = re.search(r'(\d+) passed, (\d+) failed', built)
    assert m and int(m.group(2)) == 0 and int(m.group(1)) > 1000, built
    vectors = (ROOT / 'firmware/test/vectors.h').read_text()
    assert vectors.count('{"') == (ROOT / 'docs/protocol_vectors.json').read_text().count(
        '"name"')
