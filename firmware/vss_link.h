// The vss_ros link protocol (docs/protocol.md), device side: COBS, CRC-16, frames.
// Portable C++11 without Arduino headers: built for the AVR and, for tests, on the host.
#ifndef VSS_LINK_H
#define VSS_LINK_H

#include <stdint.h>

namespace vss {

const uint8_t PROTOCOL_VERSION = 1;
const uint8_t MAX_FRAME = 64;        // longest encoded frame, delimiter excluded
const uint8_t MAX_PAYLOAD = 40;

enum FrameType : uint8_t {
  HELLO_REQUEST = 0x1, CONFIG = 0x2, ENABLE = 0x3, HOME = 0x4, COMMAND = 0x5,
  HELLO = 0x8, CONFIG_ACK = 0x9, SAMPLE = 0xA, ERROR = 0xB,
};

enum ErrorCode : uint8_t {
  ERR_BAD_FRAME = 1, ERR_VERSION = 2, ERR_BAD_CONFIG = 3, ERR_NOT_READY = 4,
  ERR_UNKNOWN_TYPE = 5,
};

enum StatusBits : uint8_t {
  HOMING_MASK = 0x03, ST_WATCHDOG = 0x04, ST_SATURATED = 0x08, ST_ENABLED = 0x10,
};

enum Homing : uint8_t { UNHOMED = 0, HOMING = 1, HOMED = 2, HOMING_FAILED = 3 };

// CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, not reflected, no final XOR.
uint16_t crc16(const uint8_t *data, uint8_t len, uint16_t crc = 0xFFFF);

// COBS; encode returns the encoded length (no delimiter); decode returns the decoded
// length or -1 for a malformed input.
uint8_t cobs_encode(const uint8_t *in, uint8_t len, uint8_t *out);
int cobs_decode(const uint8_t *in, uint8_t len, uint8_t *out);

// Payload length of a frame type, -1 for an unknown type.
int payload_length(uint8_t type);

// One frame on the wire (COBS + 0x00); out must hold len + 7 bytes. Returns its length.
uint8_t build_frame(uint8_t type, uint16_t seq, const uint8_t *payload, uint8_t len,
                    uint8_t *out);

enum DecodeResult : uint8_t { DECODED, BAD_COBS, BAD_LENGTH, BAD_CRC, BAD_VERSION, BAD_TYPE };

struct Frame {
  uint8_t type;
  uint16_t seq;
  uint8_t version;
  uint8_t len;
  uint8_t payload[MAX_PAYLOAD];
};

// Decode one COBS-encoded frame (delimiter excluded).
DecodeResult decode_frame(const uint8_t *enc, uint8_t len, Frame &out);

// Collects bytes up to the 0x00 delimiter; overlong runs are dropped as one bad frame.
class Receiver {
 public:
  Receiver() : len_(0), overlong_(false) {}
  // Returns true when a frame (possibly invalid) ended with this byte: see result().
  bool feed(uint8_t byte);
  DecodeResult result() const { return result_; }
  const Frame &frame() const { return frame_; }

 private:
  uint8_t buf_[MAX_FRAME];
  uint8_t len_;
  bool overlong_;
  DecodeResult result_;
  Frame frame_;
};

// Little-endian fields.
inline void put_u16(uint8_t *p, uint16_t v) { p[0] = v & 0xFF; p[1] = v >> 8; }
inline void put_u32(uint8_t *p, uint32_t v) {
  for (uint8_t i = 0; i < 4; ++i) p[i] = (v >> (8 * i)) & 0xFF;
}
inline uint16_t get_u16(const uint8_t *p) { return p[0] | (uint16_t(p[1]) << 8); }
inline int16_t get_i16(const uint8_t *p) { return int16_t(get_u16(p)); }
void put_f32(uint8_t *p, float v);

// Device -> host frames.
uint8_t encode_hello(uint8_t *out, uint16_t seq, uint8_t fw_major, uint8_t fw_minor,
                     uint8_t fw_patch, uint32_t device_id, float q1_counts_per_m,
                     float q2_counts_per_rad, uint8_t r_bits, uint16_t sample_rate,
                     int32_t max_rate1, int32_t max_rate2, int32_t q1_home);
uint8_t encode_config_ack(uint8_t *out, uint16_t seq, uint16_t scale1, uint16_t scale2,
                          uint16_t watchdog_ms, uint16_t sample_rate);
uint8_t encode_sample(uint8_t *out, uint16_t seq, uint32_t time_us, int32_t q1, int32_t q2,
                      uint16_t r_raw, uint8_t status, uint16_t last_command);
uint8_t encode_error(uint8_t *out, uint16_t seq, uint8_t code, uint8_t frame_type,
                     uint16_t detail);

// Decimal text of v (no 32-bit division: cheap on the AVR); returns the end (a 0 byte).
char *format_i32(char *out, int32_t v);

// Setpoint scaling: int16 * scale in 32 bit, clamped to +-max_rate; sets *clamped.
int32_t device_setpoint(int16_t n, uint16_t scale, int32_t max_rate, bool *clamped);

}  // namespace vss

#endif
