"""The link's limits, declared once in vss_ros.link_limits: the firmware's generated header
is current, the emulator takes and refuses what the declaration says, and the watchdog cap
keeps the promise that the motors stop within STOP_WITHIN_MS at every accepted rate."""
from pathlib import Path
import subprocess
import sys

import pytest

from vss_ros import link_limits as lim
from vss_ros.link import LinkConfig
from vss_ros.protocol import (
    Command,
    Config,
    ConfigAck,
    Enable,
    encode,
    Error,
    ErrorCode,
    FrameDecoder,
    Hello,
    HelloRequest,
)
from vss_ros.rig import load_rig
from vss_ros_sim.device import DeviceCore, DeviceOptions

ROOT = Path(__file__).resolve().parent.parent
RIG = load_rig()


def test_the_firmware_header_is_generated_from_the_declaration():
    header = ROOT / 'firmware/vss_limits.h'
    assert header.read_text() == lim.c_header(), (
        'firmware/vss_limits.h is out of date with vss_ros/link_limits.py: run '
        '`make -C firmware limits` and commit the header')
    # the Makefile's way: the module as a plain script, without the package
    out = subprocess.run([sys.executable, str(ROOT / 'vss_ros/link_limits.py')],
                         capture_output=True, text=True, check=True, cwd='/')
    assert out.stdout == lim.c_header()
    for name in ('WATCHDOG_MS_DEFAULT', 'WATCHDOG_MS_MIN', 'WATCHDOG_MS_MAX',
                 'SAMPLE_RATE_DEFAULT', 'SCALE_MIN', 'SCALE_POWER_ON', 'STOP_WITHIN_MS'):
        assert f'const uint16_t {name} = {getattr(lim, name)};' in header.read_text()


def test_the_firmware_checks_config_through_the_header():
    """The firmware names its CONFIG limits and power-on values from vss_limits.h (the host
    unit test, test_firmware, checks the values it enforces at their boundaries)."""
    src = (ROOT / 'firmware/vss_device.cpp').read_text()
    assert '#include "vss_limits.h"' in src
    for name in ('SCALE_MIN', 'WATCHDOG_MS_MIN', 'WATCHDOG_MS_MAX', 'sample_rate_accepted(',
                 'SAMPLE_RATE_DEFAULT', 'WATCHDOG_MS_DEFAULT', 'SCALE_POWER_ON'):
        assert name in src, name


def test_the_protocol_document_states_the_declared_limits():
    doc = (ROOT / 'docs/protocol.md').read_text()
    assert f'watchdog_ms {lim.WATCHDOG_MS_MIN} .. {lim.WATCHDOG_MS_MAX}' in doc
    assert ', '.join(map(str, lim.SAMPLE_RATES)) + ' Hz' in doc
    assert f'never more than {lim.WATCHDOG_MS_HOST_MAX} ms' in doc


@pytest.mark.parametrize('rate', lim.SAMPLE_RATES)
def test_the_watchdog_cap_is_the_longest_that_keeps_the_promise(rate):
    period = 1000.0 / rate
    cap = lim.watchdog_cap_ms(rate)
    assert cap + period <= lim.STOP_WITHIN_MS < cap + 1 + period
    assert lim.watchdog_max_ms(rate) == min(cap, lim.WATCHDOG_MS_HOST_MAX)
    assert lim.WATCHDOG_MS_MIN <= lim.watchdog_max_ms(rate) <= lim.WATCHDOG_MS_MAX


def _config_reply(config, baud=lim.BAUD_DEFAULT):
    """The emulator's answer to one CONFIG on a link of ``baud``: ConfigAck or Error."""
    dev = DeviceCore(RIG, options=DeviceOptions(baud=baud))
    dev.receive(encode(HelloRequest(), 0))
    dev.out.clear()
    dev.receive(encode(config, 1))
    (body,) = [p.body for p in FrameDecoder().feed(bytes(dev.out))]
    return body


@pytest.mark.parametrize('fields, bad', [
    ((lim.SCALE_MIN, lim.SCALE_MIN, lim.WATCHDOG_MS_MIN, 200), None),
    ((lim.SCALE_MAX, lim.SCALE_MAX, lim.WATCHDOG_MS_MAX, 400), None),
    ((lim.SCALE_MIN - 1, 16, 80, 200), 0),
    ((1, lim.SCALE_MIN - 1, 80, 200), 1),
    ((1, 16, lim.WATCHDOG_MS_MIN - 1, 200), 2),
    ((1, 16, lim.WATCHDOG_MS_MAX + 1, 200), 2),
    ((1, 16, 80, 300), 3),
    ((1, 16, 80, 0), 3),
    ((1, 16, 80, 500), 3),             # 120000 bit/s of samples: not at 115200 baud
    ((1, 16, 80, 1000), 3),
])
def test_the_emulator_takes_and_refuses_configs_as_declared(fields, bad):
    assert lim.bad_config_field(*fields) == bad
    body = _config_reply(Config(*fields))
    if bad is None:
        assert body == ConfigAck(*fields)
    else:
        assert body == Error(ErrorCode.BAD_CONFIG, 2, bad)


def test_every_declared_rate_is_taken_by_the_emulator_where_the_baud_carries_it():
    for rate in lim.SAMPLE_RATES:
        assert _config_reply(Config(1, 16, 80, rate), 1_000_000) == ConfigAck(1, 16, 80, rate)
        carried = rate * lim.SAMPLE_BITS <= 115200
        assert (_config_reply(Config(1, 16, 80, rate)) == ConfigAck(1, 16, 80, rate)) == carried
        assert lim.sample_rate_carried(rate) == carried == (rate <= 400)


def test_the_emulator_powers_on_with_the_declared_values():
    dev = DeviceCore(RIG)
    dev.receive(encode(HelloRequest(), 0))
    (hello,) = [p.body for p in FrameDecoder().feed(bytes(dev.out))]
    assert isinstance(hello, Hello)
    assert dev.watchdog_ms == lim.WATCHDOG_MS_DEFAULT == LinkConfig().watchdog_ms
    assert dev.scale == (lim.SCALE_POWER_ON, lim.SCALE_POWER_ON)


@pytest.mark.parametrize('rate', lim.SAMPLE_RATES)
def test_the_emulator_stops_within_the_promise_at_the_host_cap(rate):
    """At each rate, with the longest watchdog the host configures there, the emulated
    device stops the motors within STOP_WITHIN_MS of the last command (device time)."""
    cfg = LinkConfig(watchdog_ms=lim.watchdog_max_ms(rate))
    cfg.check_rate(rate)
    dev = DeviceCore(RIG.replace(sample_rate=float(rate)), options=DeviceOptions(baud=1_000_000))
    dev.receive(encode(HelloRequest(), 0) + encode(Config(1, 16, cfg.watchdog_ms, rate), 1)
                + encode(Enable(1), 2))
    dev.tick()
    dev.receive(encode(Command(0, 0), 3))
    for _ in range(2 * rate):
        dev.tick()
        if dev.latched:
            break
    assert dev.latched and not dev.enabled
    assert dev.tripped_at - dev.last_valid <= lim.STOP_WITHIN_MS * 1e-3
