// Hardware abstraction of the rig's Arduino Mega 2560: everything a different wiring
// changes is in hal_mega.cpp, behind these functions.
#ifndef VSS_HAL_H
#define VSS_HAL_H

#include <stdint.h>

#include "vss_device.h"

// the host link's baud rate (make VSS_BAUD=...)
#ifndef VSS_BAUD
#define VSS_BAUD 115200UL
#endif

void hal_begin(uint16_t sample_rate);
void hal_set_sample_rate(uint16_t hz);
// The inputs latched by the sample timer, once per period: true when a new sample is due.
bool hal_take_sample(vss::Inputs &in, uint32_t &time_us);
uint32_t hal_time_us();                    // device time now [us] (continuous across rates)
int hal_host_read();                       // a byte from the host, -1 if none
void hal_host_write(const uint8_t *data, uint8_t len);
void hal_drives(int32_t v1, int32_t v2, bool enabled);   // [counts/s]
void hal_busy(bool on);                    // timing pin: high while a sample is processed
void hal_idle();                           // sleep until an interrupt if nothing is due

#endif
