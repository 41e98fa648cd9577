// The link's limits (docs/protocol.md sections 3 and 6) for the firmware.
// Generated from vss_ros/link_limits.py by `make -C firmware limits`: do not edit.
#ifndef VSS_LIMITS_H
#define VSS_LIMITS_H

#include <stdint.h>

namespace vss {

const uint16_t STOP_WITHIN_MS = 100;        // motors stopped within this of silence [ms]
const uint16_t WATCHDOG_MS_DEFAULT = 80;    // power-on watchdog [ms]
const uint16_t WATCHDOG_MS_MIN = 10;        // CONFIG watchdog_ms: MIN .. MAX [ms]
const uint16_t WATCHDOG_MS_MAX = 1000;
const uint16_t SAMPLE_RATE_DEFAULT = 200;   // power-on sample rate [Hz]
const uint16_t SCALE_MIN = 1;               // CONFIG scale1, scale2: at least this
const uint16_t SCALE_POWER_ON = 1;          // scales before the first CONFIG

// CONFIG sample_rate: one of these [Hz]
inline bool sample_rate_accepted(uint16_t hz) {
  return hz == 50 || hz == 100 || hz == 200 || hz == 250 ||
         hz == 400 || hz == 500 || hz == 1000;
}

// CONFIG sample_rate: the link of `baud` carries its samples
inline bool sample_rate_carried(uint16_t hz, uint32_t baud) {
  return uint32_t(hz) * 240UL <= baud;
}

}  // namespace vss

#endif
