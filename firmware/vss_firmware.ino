// vss_ros firmware for the rig's Arduino Mega 2560: the link protocol of
// docs/protocol.md between the host's bridge node and the encoders and Elmo drives.
// The logic is in vss_device.cpp (portable, unit-tested on the host), the wiring in
// hal_mega.cpp.
#include "hal.h"
#include "vss_device.h"
#include "vss_limits.h"

static void write_host(const uint8_t *data, uint8_t len) { hal_host_write(data, len); }

// This rig's constants (the HELLO reports them; the bridge checks them against its rig
// file): 2000 counts per motor revolution, gear 66 (q2), 1e-5 m per count (q1), 10 bit
// output encoder.
static const vss::DeviceConstants RIG = {
    0x56534101UL,        // device id
    100000.0f,           // q1 counts per m
    21008.403f,          // q2 counts per rad (1 / 4.76e-5)
    10,                  // output encoder bits
    10000L,              // motor-1 drive limit [counts/s] (0.1 m/s)
    420000L,             // motor-2 drive limit [counts/s] (20 rad/s)
    1899L,               // q1 count at the reference switch (0.01899 m: Kvsa 400 Nm/rad)
    2000L,               // motor-2 counts per revolution (index spacing)
};

static vss::Device device(RIG, write_host, VSS_BAUD);
static uint16_t rate = vss::SAMPLE_RATE_DEFAULT;

void setup() { hal_begin(rate); }

void loop() {
  int b;
  while ((b = hal_host_read()) >= 0) device.receive(uint8_t(b), hal_time_us());
  if (device.sample_rate() != rate) {     // a CONFIG's new rate: from now on
    rate = device.sample_rate();
    hal_set_sample_rate(rate);
  }
  vss::Inputs in;
  uint32_t t;
  if (hal_take_sample(in, t)) {
    hal_busy(true);
    vss::Outputs out;
    device.tick(in, t, out);
    hal_drives(out.v1, out.v2, out.drives_enabled);
    hal_busy(false);
  }
  hal_idle();
}
