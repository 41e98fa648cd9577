// The vss_ros link protocol, device side (see vss_link.h and docs/protocol.md).
#include "vss_link.h"

#include <string.h>
#ifdef __AVR__
#include <util/crc16.h>     // avr-libc: the same CRC in hand-written assembly
#endif

namespace vss {

uint16_t crc16(const uint8_t *data, uint8_t len, uint16_t crc) {
  for (uint8_t i = 0; i < len; ++i) {
#ifdef __AVR__
    crc = _crc_xmodem_update(crc, data[i]);
#else
    crc ^= uint16_t(data[i]) << 8;
    for (uint8_t b = 0; b < 8; ++b) crc = (crc & 0x8000) ? (crc << 1) ^ 0x1021 : crc << 1;
#endif
  }
  return crc;
}

char *format_i32(char *out, int32_t v) {
  static const uint32_t P10[10] = {1000000000UL, 100000000UL, 10000000UL, 1000000UL,
                                   100000UL, 10000UL, 1000UL, 100UL, 10UL, 1UL};
  uint32_t u = v < 0 ? uint32_t(-(v + 1)) + 1 : uint32_t(v);
  if (v < 0) *out++ = '-';
  bool started = false;
  for (uint8_t i = 0; i < 10; ++i) {        // subtraction, no 32-bit division
    uint8_t d = 0;
    while (u >= P10[i]) {
      u -= P10[i];
      ++d;
    }
    if (d || started || i == 9) {
      *out++ = char('0' + d);
      started = true;
    }
  }
  *out = 0;
  return out;
}

uint8_t cobs_encode(const uint8_t *in, uint8_t len, uint8_t *out) {
  uint8_t code_at = 0, o = 1, code = 1;
  for (uint8_t i = 0; i < len; ++i) {
    if (in[i] == 0) {
      out[code_at] = code;
      code_at = o++;
      code = 1;
    } else {
      out[o++] = in[i];
      if (++code == 0xFF) {      // a full block of 254 non-zero bytes
        out[code_at] = code;
        code_at = o++;
        code = 1;
      }
    }
  }
  out[code_at] = code;
  return o;
}

int cobs_decode(const uint8_t *in, uint8_t len, uint8_t *out) {
  uint8_t i = 0, o = 0;
  while (i < len) {
    uint8_t code = in[i++];
    if (code == 0) return -1;
    for (uint8_t k = 1; k < code; ++k) {
      if (i >= len) return -1;
      uint8_t b = in[i++];
      if (b == 0) return -1;
      out[o++] = b;
    }
    if (code != 0xFF && i < len) out[o++] = 0;
  }
  return o;
}

int payload_length(uint8_t type) {
  switch (type) {
    case HELLO_REQUEST: return 1;
    case CONFIG: return 8;
    case ENABLE: return 1;
    case HOME: return 0;
    case COMMAND: return 4;
    case HELLO: return 31;
    case CONFIG_ACK: return 8;
    case SAMPLE: return 17;
    case ERROR: return 4;
    default: return -1;
  }
}

uint8_t build_frame(uint8_t type, uint16_t seq, const uint8_t *payload, uint8_t len,
                    uint8_t *out) {
  uint8_t raw[MAX_PAYLOAD + 5];
  raw[0] = (PROTOCOL_VERSION << 4) | (type & 0x0F);
  put_u16(raw + 1, seq);
  memcpy(raw + 3, payload, len);
  put_u16(raw + 3 + len, crc16(raw, 3 + len));
  uint8_t n = cobs_encode(raw, len + 5, out);
  out[n] = 0;
  return n + 1;
}

DecodeResult decode_frame(const uint8_t *enc, uint8_t len, Frame &out) {
  uint8_t raw[MAX_FRAME];
  if (len > MAX_FRAME) return BAD_LENGTH;
  int n = cobs_decode(enc, len, raw);
  if (n < 0) return BAD_COBS;
  if (n < 5) return BAD_LENGTH;
  uint16_t crc = get_u16(raw + n - 2);
  if (crc16(raw, n - 2) != crc) return BAD_CRC;
  out.version = raw[0] >> 4;
  out.type = raw[0] & 0x0F;
  out.seq = get_u16(raw + 1);
  if (out.version != PROTOCOL_VERSION) return BAD_VERSION;
  int want = payload_length(out.type);
  if (want < 0) return BAD_TYPE;
  if (n - 5 != want) return BAD_LENGTH;
  out.len = uint8_t(want);
  memcpy(out.payload, raw + 3, out.len);
  return DECODED;
}

bool Receiver::feed(uint8_t byte) {
  if (byte != 0) {
    if (len_ < MAX_FRAME) {
      buf_[len_++] = byte;
    } else {
      overlong_ = true;
    }
    return false;
  }
  if (len_ == 0 && !overlong_) return false;     // an empty frame (idle delimiters)
  result_ = overlong_ ? BAD_LENGTH : decode_frame(buf_, len_, frame_);
  len_ = 0;
  overlong_ = false;
  return true;
}

void put_f32(uint8_t *p, float v) {
  uint32_t u;
  memcpy(&u, &v, 4);    // IEEE 754 single on the AVR and the host
  put_u32(p, u);
}

uint8_t encode_hello(uint8_t *out, uint16_t seq, uint8_t fw_major, uint8_t fw_minor,
                     uint8_t fw_patch, uint32_t device_id, float q1_counts_per_m,
                     float q2_counts_per_rad, uint8_t r_bits, uint16_t sample_rate,
                     int32_t max_rate1, int32_t max_rate2, int32_t q1_home) {
  uint8_t p[31];
  p[0] = PROTOCOL_VERSION;
  p[1] = fw_major;
  p[2] = fw_minor;
  p[3] = fw_patch;
  put_u32(p + 4, device_id);
  put_f32(p + 8, q1_counts_per_m);
  put_f32(p + 12, q2_counts_per_rad);
  p[16] = r_bits;
  put_u16(p + 17, sample_rate);
  put_u32(p + 19, uint32_t(max_rate1));
  put_u32(p + 23, uint32_t(max_rate2));
  put_u32(p + 27, uint32_t(q1_home));
  return build_frame(HELLO, seq, p, sizeof p, out);
}

uint8_t encode_config_ack(uint8_t *out, uint16_t seq, uint16_t scale1, uint16_t scale2,
                          uint16_t watchdog_ms, uint16_t sample_rate) {
  uint8_t p[8];
  put_u16(p, scale1);
  put_u16(p + 2, scale2);
  put_u16(p + 4, watchdog_ms);
  put_u16(p + 6, sample_rate);
  return build_frame(CONFIG_ACK, seq, p, sizeof p, out);
}

uint8_t encode_sample(uint8_t *out, uint16_t seq, uint32_t time_us, int32_t q1, int32_t q2,
                      uint16_t r_raw, uint8_t status, uint16_t last_command) {
  uint8_t p[17];
  put_u32(p, time_us);
  put_u32(p + 4, uint32_t(q1));
  put_u32(p + 8, uint32_t(q2));
  put_u16(p + 12, r_raw);
  p[14] = status;
  put_u16(p + 15, last_command);
  return build_frame(SAMPLE, seq, p, sizeof p, out);
}

uint8_t encode_error(uint8_t *out, uint16_t seq, uint8_t code, uint8_t frame_type,
                     uint16_t detail) {
  uint8_t p[4] = {code, frame_type, 0, 0};
  put_u16(p + 2, detail);
  return build_frame(ERROR, seq, p, sizeof p, out);
}

int32_t device_setpoint(int16_t n, uint16_t scale, int32_t max_rate, bool *clamped) {
  int32_t v = int32_t(n) * int32_t(scale);      // |v| <= 32768 * 65535 < 2^31
  if (v > max_rate) {
    *clamped = true;
    return max_rate;
  }
  if (v < -max_rate) {
    *clamped = true;
    return -max_rate;
  }
  return v;
}

}  // namespace vss
