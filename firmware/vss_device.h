// The device's logic: frames in, samples out, watchdog, setpoint scaling, homing.
// Portable C++11 (no Arduino headers); the sketch feeds it bytes and latched inputs and
// applies its outputs through hal.h. It follows the rules of docs/protocol.md section 6,
// as the Python emulator (vss_ros_sim/device.py) does.
#ifndef VSS_DEVICE_H
#define VSS_DEVICE_H

#include <stdint.h>

#include "vss_link.h"

namespace vss {

// Constants of this rig's hardware (the HELLO reports them; the bridge checks them
// against its rig file).
struct DeviceConstants {
  uint32_t device_id;
  float q1_counts_per_m;       // motor-1 encoder at the joint
  float q2_counts_per_rad;     // motor-2 encoder at the joint
  uint8_t r_bits;              // absolute output encoder
  int32_t max_rate1;           // drive limits [counts/s]
  int32_t max_rate2;
  int32_t q1_home;             // q1 count at the reference switch
  int32_t q2_counts_per_rev;   // motor-2 counts between index pulses
};

// What the sketch latches at the sampling instant (raw counters never reset).
struct Inputs {
  int32_t q1_raw;
  int32_t q2_raw;
  uint16_t r_raw;
  bool q1_switch;              // q1 at (or past) its reference switch
  uint8_t index_events;        // +1 for every motor-2 index pulse
  int32_t index_raw;           // q2_raw latched at the last index pulse
};

struct Outputs {
  int32_t v1, v2;              // drive velocity setpoints [counts/s]
  bool drives_enabled;
  uint16_t sample_rate;        // [Hz] for the sample timer
};

typedef void (*WriteFn)(const uint8_t *data, uint8_t len);

class Device {
 public:
  // baud: the host link's; a CONFIG whose sample stream it cannot carry is refused
  Device(const DeviceConstants &k, WriteFn write, uint32_t baud = 115200UL);
  // One received byte; now_us is the device time of its arrival (a valid COMMAND feeds
  // the watchdog from there).
  void receive(uint8_t byte, uint32_t now_us);
  // One sample period at device time time_us: watchdog, homing, the SAMPLE frame.
  void tick(const Inputs &in, uint32_t time_us, Outputs &out);

  uint16_t sample_rate() const { return rate_; }
  bool enabled() const { return enabled_; }
  bool latched() const { return latched_; }
  Homing homing() const { return homing_; }
  int32_t setpoint2() const { return sp2_; }
  uint16_t scale2() const { return scale2_; }

 private:
  void send(uint8_t len);
  void error(uint8_t code, uint8_t type, uint16_t detail);
  void on_frame(const Frame &f, uint32_t now_us);
  void stop();
  void homing_step(const Inputs &in, Outputs &out);

  DeviceConstants k_;
  WriteFn write_;
  uint32_t baud_;
  Receiver rx_;
  uint8_t buf_[MAX_FRAME + 2];
  uint16_t seq_;
  uint16_t bad_frames_;
  uint16_t rate_, scale1_, scale2_, watchdog_ms_;
  bool streaming_, enabled_, latched_, saturated_;
  Homing homing_;
  uint32_t last_valid_us_, now_us_;
  uint16_t last_cmd_;
  int32_t sp1_, sp2_;
  int32_t off1_, off2_;
  // homing
  uint8_t phase_;
  uint16_t phase_ticks_, settle_ticks_;
  uint32_t homing_ticks_;
  uint8_t index_seen_;
};

}  // namespace vss

#endif
