"""The serial link's limits, declared once: what a CONFIG may carry, the device's power-on
settings, and the host's watchdog cap that keeps the link's promise.

The promise (docs/protocol.md section 6): the motors stop within ``STOP_WITHIN_MS`` of the
last valid command. The device checks its watchdog once per sample period, so they stop
within ``watchdog_ms`` + one period; the host therefore configures at most
``watchdog_max_ms(sample_rate)`` (95 ms at 200 Hz), while the device accepts up to
``WATCHDOG_MS_MAX``.

Read by ``vss_ros.link``, the bridge node and the emulator (``vss_ros_sim.device``); the
firmware's copy is ``firmware/vss_limits.h``, generated from this module
(``make -C firmware limits``) and checked by test/test_link_limits.py. Standard library only:
the Makefile runs this file as a script.
"""
from __future__ import annotations

import math
import sys

STOP_WITHIN_MS = 100        # [ms] the motors stop within this of the last valid command
WATCHDOG_MS_DEFAULT = 80    # [ms] the host's default and the device's power-on value
WATCHDOG_MS_MIN = 10        # [ms] the device accepts watchdog_ms in MIN..MAX (CONFIG field 2)
WATCHDOG_MS_MAX = 1000
SAMPLE_RATES = (50, 100, 200, 250, 400, 500, 1000)   # [Hz] the device accepts (field 3)
SAMPLE_RATE_DEFAULT = 200   # [Hz] the firmware's power-on rate
SCALE_MIN = 1               # [counts/s per setpoint LSB] scale1, scale2 (fields 0, 1): uint16
SCALE_MAX = 65535
SCALE_POWER_ON = 1          # the device's scales before its first CONFIG
SAMPLE_BITS = 240           # [bit] one SAMPLE on the wire: 24 bytes of 10 bit times (8N1)
BAUD_DEFAULT = 115200       # [bit/s] the host link's default baud rate


def sample_rate_carried(sample_rate: int, baud: int = BAUD_DEFAULT) -> bool:
    """Whether a link of ``baud`` [bit/s] carries the sample stream of ``sample_rate`` [Hz]
    (``SAMPLE_BITS`` per sample): 400 Hz at 115200 (83 %), 1000 Hz from 240000 up."""
    return sample_rate * SAMPLE_BITS <= baud


def watchdog_cap_ms(sample_rate: float) -> int:
    """The longest watchdog [ms] whose trip, checked once per period of ``sample_rate``
    [Hz], still stops the motors within ``STOP_WITHIN_MS``: 95 at 200 Hz, 80 at 50 Hz."""
    return math.floor(STOP_WITHIN_MS - 1000.0 / sample_rate)


# [ms] the longest watchdog a LinkConfig takes: the cap at the default rate, which holds at
# every faster one; a session at a slower rate is held to that rate's cap
WATCHDOG_MS_HOST_MAX = watchdog_cap_ms(SAMPLE_RATE_DEFAULT)


def watchdog_max_ms(sample_rate: float) -> int:
    """The longest watchdog [ms] the host configures at ``sample_rate`` [Hz]."""
    return min(WATCHDOG_MS_HOST_MAX, watchdog_cap_ms(sample_rate))


def bad_config_field(scale1: int, scale2: int, watchdog_ms: int, sample_rate: int,
                     baud: int = BAUD_DEFAULT) -> int | None:
    """The device's rule for a CONFIG on a link of ``baud``: the index of the first field it
    refuses (the detail of its ERROR BAD_CONFIG), None when it takes them all."""
    ok = (scale1 >= SCALE_MIN, scale2 >= SCALE_MIN,
          WATCHDOG_MS_MIN <= watchdog_ms <= WATCHDOG_MS_MAX,
          sample_rate in SAMPLE_RATES and sample_rate_carried(sample_rate, baud))
    return next((i for i, good in enumerate(ok) if not good), None)


# the firmware's constants: (name, value, comment)
_C_CONSTANTS = (
    ('STOP_WITHIN_MS', STOP_WITHIN_MS, 'motors stopped within this of silence [ms]'),
    ('WATCHDOG_MS_DEFAULT', WATCHDOG_MS_DEFAULT, 'power-on watchdog [ms]'),
    ('WATCHDOG_MS_MIN', WATCHDOG_MS_MIN, 'CONFIG watchdog_ms: MIN .. MAX [ms]'),
    ('WATCHDOG_MS_MAX', WATCHDOG_MS_MAX, ''),
    ('SAMPLE_RATE_DEFAULT', SAMPLE_RATE_DEFAULT, 'power-on sample rate [Hz]'),
    ('SCALE_MIN', SCALE_MIN, 'CONFIG scale1, scale2: at least this'),
    ('SCALE_POWER_ON', SCALE_POWER_ON, 'scales before the first CONFIG'),
)


def c_header() -> str:
    """``firmware/vss_limits.h``: the constants above and the accepted rates, in C++11."""
    out = ["// The link's limits (docs/protocol.md sections 3 and 6) for the firmware.",
           '// Generated from vss_ros/link_limits.py by `make -C firmware limits`: do not edit.',
           '#ifndef VSS_LIMITS_H', '#define VSS_LIMITS_H', '', '#include <stdint.h>', '',
           'namespace vss {', '']
    for name, value, comment in _C_CONSTANTS:
        decl = f'const uint16_t {name} = {value};'
        out.append(f'{decl:<44}// {comment}' if comment else decl)
    tests = [f'hz == {r}' for r in SAMPLE_RATES]
    out += ['', '// CONFIG sample_rate: one of these [Hz]',
            'inline bool sample_rate_accepted(uint16_t hz) {',
            '  return ' + ' ||\n         '.join(
                ' || '.join(tests[i:i + 4]) for i in range(0, len(tests), 4)) + ';',
            '}', '', '// CONFIG sample_rate: the link of `baud` carries its samples',
            'inline bool sample_rate_carried(uint16_t hz, uint32_t baud) {',
            f'  return uint32_t(hz) * {SAMPLE_BITS}UL <= baud;',
            '}', '', '}  // namespace vss', '', '#endif', '']
    return '\n'.join(out)


if __name__ == '__main__':
    sys.stdout.write(c_header())
