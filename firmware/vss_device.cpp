// The device's logic (see vss_device.h).
#include "vss_device.h"

#include "vss_limits.h"

namespace vss {

namespace {
const uint8_t FW_MAJOR = 1, FW_MINOR = 0, FW_PATCH = 0;
const float TWO_PI = 6.283185307f;
// homing phases
enum : uint8_t { P_Q1 = 0, P_Q1_BACK, P_Q1_SLOW, P_SEEK, P_INDEX, P_CENTRE };
const int32_t HOME_V1 = 1000;        // [counts/s] q1 towards its switch (0.01 m/s)
const int32_t SLOW_V1 = 40;          // [counts/s] the final approach: < 1 count per sample
const float HOME_V2_RAD = 0.5f;      // [rad/s] q2 positioning limit
const float INDEX_V2_RAD = 0.1f;     // [rad/s] q2 while looking for the index
const float HOME_TIMEOUT_S = 8.0f;

int32_t clamp(int32_t v, int32_t lim) { return v > lim ? lim : (v < -lim ? -lim : v); }
}  // namespace

Device::Device(const DeviceConstants &k, WriteFn write, uint32_t baud)
    : k_(k), write_(write), baud_(baud), seq_(0), bad_frames_(0), rate_(SAMPLE_RATE_DEFAULT),
      scale1_(SCALE_POWER_ON), scale2_(SCALE_POWER_ON), watchdog_ms_(WATCHDOG_MS_DEFAULT),
      streaming_(false), enabled_(false), latched_(false),
      saturated_(false), homing_(UNHOMED), last_valid_us_(0), now_us_(0), last_cmd_(0),
      sp1_(0), sp2_(0), off1_(0), off2_(0), phase_(P_Q1), phase_ticks_(0), settle_ticks_(0),
      homing_ticks_(0), index_seen_(0) {}

void Device::send(uint8_t len) {
  write_(buf_, len);
  ++seq_;
}

void Device::error(uint8_t code, uint8_t type, uint16_t detail) {
  send(encode_error(buf_, seq_, code, type, detail));
}

void Device::stop() {
  sp1_ = sp2_ = 0;
  if (homing_ == HOMING) homing_ = UNHOMED;
}

void Device::receive(uint8_t byte, uint32_t now_us) {
  if (!rx_.feed(byte)) return;
  switch (rx_.result()) {
    case DECODED:
      on_frame(rx_.frame(), now_us);
      break;
    case BAD_VERSION:                  // the frame's own type nibble, our version
      error(ERR_VERSION, rx_.frame().type, PROTOCOL_VERSION);
      break;
    case BAD_TYPE:
      error(ERR_UNKNOWN_TYPE, rx_.frame().type, 0);
      break;
    default:
      error(ERR_BAD_FRAME, 0, ++bad_frames_);
  }
}

void Device::on_frame(const Frame &f, uint32_t now_us) {
  const uint8_t *p = f.payload;
  switch (f.type) {
    case HELLO_REQUEST:                  // a fresh session; homing and the latch survive it
      streaming_ = false;
      enabled_ = false;
      stop();
      send(encode_hello(buf_, seq_, FW_MAJOR, FW_MINOR, FW_PATCH, k_.device_id,
                        k_.q1_counts_per_m, k_.q2_counts_per_rad, k_.r_bits, rate_,
                        k_.max_rate1, k_.max_rate2, k_.q1_home));
      break;
    case CONFIG: {
      uint16_t s1 = get_u16(p), s2 = get_u16(p + 2), wd = get_u16(p + 4), r = get_u16(p + 6);
      uint8_t bad = 0xFF;
      // the limits of vss_limits.h (vss_ros/link_limits.py: bad_config_field)
      if (s1 < SCALE_MIN) bad = 0;
      else if (s2 < SCALE_MIN) bad = 1;
      else if (wd < WATCHDOG_MS_MIN || wd > WATCHDOG_MS_MAX) bad = 2;
      else if (!sample_rate_accepted(r) || !sample_rate_carried(r, baud_)) bad = 3;
      if (bad != 0xFF) {
        error(ERR_BAD_CONFIG, CONFIG, bad);
        break;
      }
      scale1_ = s1;
      scale2_ = s2;
      watchdog_ms_ = wd;
      rate_ = r;
      streaming_ = true;
      send(encode_config_ack(buf_, seq_, s1, s2, wd, r));
      break;
    }
    case ENABLE:
      enabled_ = p[0] != 0;
      if (enabled_) {                    // only ENABLE(1) clears a latched watchdog
        latched_ = false;
        last_valid_us_ = now_us;
      } else {
        stop();
      }
      break;
    case HOME:
      if (!enabled_) {
        error(ERR_NOT_READY, HOME, latched_ ? 1 : 0);
        break;
      }
      homing_ = HOMING;
      phase_ = P_Q1;
      phase_ticks_ = settle_ticks_ = 0;
      homing_ticks_ = 0;
      sp1_ = sp2_ = 0;
      break;
    case COMMAND: {
      if (!enabled_) {
        error(ERR_NOT_READY, COMMAND, latched_ ? 1 : 0);
        break;
      }
      last_valid_us_ = now_us;
      last_cmd_ = f.seq;
      if (homing_ != HOMED) break;       // a keep-alive; homing drives the motors itself
      bool c1 = false, c2 = false;
      sp1_ = device_setpoint(get_i16(p), scale1_, k_.max_rate1, &c1);
      sp2_ = device_setpoint(get_i16(p + 2), scale2_, k_.max_rate2, &c2);
      saturated_ = saturated_ || c1 || c2;
      break;
    }
    default:
      error(ERR_UNKNOWN_TYPE, f.type, 0);
  }
}

void Device::homing_step(const Inputs &in, Outputs &out) {
  const float r_step = TWO_PI / float(1UL << k_.r_bits);
  int16_t half = int16_t(1 << (k_.r_bits - 1));
  int16_t r_s = int16_t(in.r_raw) >= half ? int16_t(in.r_raw) - 2 * half : int16_t(in.r_raw);
  float r = r_s * r_step;
  int32_t v2_lim = int32_t(HOME_V2_RAD * k_.q2_counts_per_rad);
  ++homing_ticks_;
  if (homing_ticks_ > uint32_t(HOME_TIMEOUT_S * rate_)) {
    homing_ = HOMING_FAILED;
    out.v1 = out.v2 = 0;
    return;
  }
  out.v1 = out.v2 = 0;
  switch (phase_) {
    case P_Q1:                      // q1 to its reference switch, fast ...
      if (in.q1_switch) phase_ = P_Q1_BACK;
      else out.v1 = -HOME_V1;
      break;
    case P_Q1_BACK:                 // ... off it again ...
      if (!in.q1_switch) phase_ = P_Q1_SLOW;
      else out.v1 = HOME_V1 / 4;
      break;
    case P_Q1_SLOW:                 // ... and slowly onto it: the count is exact there
      if (in.q1_switch) {
        off1_ = in.q1_raw - k_.q1_home;
        phase_ = P_SEEK;
        settle_ticks_ = 0;
      } else {
        out.v1 = -SLOW_V1;
      }
      break;
    case P_SEEK: {                  // the output half an index spacing below its zero
      float rev = k_.q2_counts_per_rev / k_.q2_counts_per_rad;
      float err = -0.5f * rev - r;
      out.v2 = clamp(int32_t(20.0f * err * k_.q2_counts_per_rad), v2_lim);
      if (err < r_step && err > -r_step) {
        if (++settle_ticks_ > rate_ / 10) {
          phase_ = P_INDEX;
          index_seen_ = in.index_events;
        }
      } else {
        settle_ticks_ = 0;
      }
      break;
    }
    case P_INDEX:                   // forward to the next index pulse: q2 count 0 there
      if (in.index_events != index_seen_) {
        off2_ = in.index_raw;
        phase_ = P_CENTRE;
        settle_ticks_ = 0;
      } else {
        out.v2 = int32_t(INDEX_V2_RAD * k_.q2_counts_per_rad);
      }
      break;
    case P_CENTRE: {                // q2 to count 0, the output settles there
      int32_t e = -(in.q2_raw - off2_);
      out.v2 = clamp(20 * e, v2_lim);
      if (e <= 2 && e >= -2) {
        if (++settle_ticks_ > rate_ / 5) {
          homing_ = HOMED;
          out.v2 = 0;
        }
      } else {
        settle_ticks_ = 0;
      }
      break;
    }
  }
}

void Device::tick(const Inputs &in, uint32_t time_us, Outputs &out) {
  now_us_ = time_us;
  // signed: a command may have arrived after this sample's instant was latched
  if (enabled_ && int32_t(time_us - last_valid_us_) >= int32_t(watchdog_ms_) * 1000L) {
    enabled_ = false;
    latched_ = true;
    stop();
  }
  if (streaming_) {
    uint8_t status = uint8_t(homing_) | (latched_ ? ST_WATCHDOG : 0) |
                     (saturated_ ? ST_SATURATED : 0) | (enabled_ ? ST_ENABLED : 0);
    send(encode_sample(buf_, seq_, time_us, in.q1_raw - off1_, in.q2_raw - off2_, in.r_raw,
                       status, last_cmd_));
    saturated_ = false;
  }
  out.v1 = out.v2 = 0;
  if (enabled_ && homing_ == HOMING) {
    homing_step(in, out);
  } else if (enabled_ && homing_ == HOMED) {
    out.v1 = sp1_;
    out.v2 = sp2_;
  }
  out.drives_enabled = enabled_;
  out.sample_rate = rate_;
}

}  // namespace vss
