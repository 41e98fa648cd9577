// The firmware's portable logic on the host (g++): the golden frames shared with the
// Python codec (docs/protocol_vectors.json), corruption, scaling, watchdog and homing, the
// CONFIG limits of vss_limits.h.
#include <math.h>
#include <stdio.h>
#include <string.h>

#include <vector>

#include "vectors.h"
#include "vss_device.h"
#include "vss_limits.h"
#include "vss_link.h"

using namespace vss;

static int failures = 0, checks = 0;
#define CHECK(cond, ...)                                        \
  do {                                                          \
    ++checks;                                                   \
    if (!(cond)) {                                              \
      ++failures;                                               \
      printf("FAIL %s:%d: %s: ", __FILE__, __LINE__, #cond);    \
      printf(__VA_ARGS__);                                      \
      printf("\n");                                             \
    }                                                           \
  } while (0)

static std::vector<uint8_t> sent;
static void capture(const uint8_t *d, uint8_t n) { sent.insert(sent.end(), d, d + n); }

static Frame decode_wire(const uint8_t *wire, uint8_t len, DecodeResult *res) {
  Frame f;
  *res = decode_frame(wire, len - 1, f);
  return f;
}

static void test_crc() {
  CHECK(crc16((const uint8_t *)"123456789", 9) == 0x29B1, "check value 0x%04X",
        crc16((const uint8_t *)"123456789", 9));
}

static void test_vectors() {
  for (int i = 0; i < N_VECTORS; ++i) {
    const Vector &v = VECTORS[i];
    uint8_t out[80];
    uint8_t n = 0;
    const double *f = v.f;
    if (!strcmp(v.type, "Hello")) {
      n = encode_hello(out, v.seq, f[1], f[2], f[3], uint32_t(f[4]), float(f[5]), float(f[6]),
                       f[7], f[8], int32_t(f[9]), int32_t(f[10]), int32_t(f[11]));
    } else if (!strcmp(v.type, "ConfigAck")) {
      n = encode_config_ack(out, v.seq, f[0], f[1], f[2], f[3]);
    } else if (!strcmp(v.type, "Sample")) {
      n = encode_sample(out, v.seq, uint32_t(f[0]), int32_t(f[1]), int32_t(f[2]), f[3], f[4],
                        f[5]);
    } else if (!strcmp(v.type, "Error")) {
      n = encode_error(out, v.seq, f[0], f[1], f[2]);
    }
    if (n) {   // device -> host: our encoder must produce the golden bytes
      CHECK(n == v.len && !memcmp(out, v.wire, n), "%s: encoded differently", v.name);
    }
    DecodeResult res;     // every vector decodes to its type, seq and fields
    Frame fr = decode_wire(v.wire, v.len, &res);
    CHECK(res == DECODED && fr.seq == v.seq, "%s: decode %d", v.name, res);
    if (!strcmp(v.type, "Config")) {
      CHECK(get_u16(fr.payload) == f[0] && get_u16(fr.payload + 2) == f[1] &&
            get_u16(fr.payload + 4) == f[2] && get_u16(fr.payload + 6) == f[3], "config");
    } else if (!strcmp(v.type, "Command")) {
      CHECK(get_i16(fr.payload) == f[0] && get_i16(fr.payload + 2) == f[1], "command");
    } else if (!strcmp(v.type, "Enable") || !strcmp(v.type, "HelloRequest")) {
      CHECK(fr.payload[0] == f[0], "%s field", v.name);
    }
  }
}

static void test_bit_flips() {
  for (int i = 0; i < N_VECTORS; ++i) {
    const Vector &v = VECTORS[i];
    for (int byte = 0; byte < v.len - 1; ++byte) {
      for (int bit = 0; bit < 8; ++bit) {
        uint8_t w[64];
        memcpy(w, v.wire, v.len);
        w[byte] ^= 1 << bit;
        Receiver rx;
        int accepted = 0;
        for (int k = 0; k < v.len; ++k)
          if (rx.feed(w[k]) && rx.result() == DECODED) ++accepted;
        CHECK(accepted == 0, "%s byte %d bit %d accepted", v.name, byte, bit);
      }
    }
  }
}

static void test_split_and_garbage() {
  Receiver rx;
  const char garbage[] = "$GPGGA,123456,5213.0,N*47\r\n";
  int ok = 0;
  for (const char *c = garbage; *c; ++c) rx.feed(uint8_t(*c));
  for (int i = 0; i < N_VECTORS; ++i)
    for (int k = 0; k < VECTORS[i].len; ++k)
      if (rx.feed(VECTORS[i].wire[k]) && rx.result() == DECODED) ++ok;
  CHECK(ok >= N_VECTORS - 1, "garbage then %d frames: %d decoded", N_VECTORS, ok);
}

static void test_format() {
  const int32_t values[] = {0, 7, -7, 420000, -420000, 2147483647L, -2147483647L - 1};
  for (int32_t v : values) {
    char a[16], b[16];
    format_i32(a, v);
    snprintf(b, sizeof b, "%ld", (long)v);
    CHECK(!strcmp(a, b), "%s vs %s", a, b);
  }
}

static void test_scaling() {
  bool c = false;
  CHECK(device_setpoint(32767, 65535, 2147483647L, &c) == 32767L * 65535L && !c, "32 bit");
  c = false;
  CHECK(device_setpoint(30000, 16, 420000, &c) == 420000 && c, "clamp +");
  c = false;
  CHECK(device_setpoint(-30000, 16, 420000, &c) == -420000 && c, "clamp -");
  c = false;
  CHECK(device_setpoint(-1234, 16, 420000, &c) == -19744 && !c, "exact");
}

static const DeviceConstants K = {0x56534101UL, 100000.0f, 21008.403f, 10, 10000, 420000,
                                  1899, 2000};

static std::vector<Frame> frames_sent() {
  std::vector<Frame> out;
  Receiver rx;
  for (uint8_t b : sent)
    if (rx.feed(b) && rx.result() == DECODED) out.push_back(rx.frame());
  sent.clear();
  return out;
}

static void host_send(Device &d, uint8_t type, uint16_t seq, const uint8_t *p, uint8_t n,
                      uint32_t t) {
  uint8_t w[80];
  uint8_t len = build_frame(type, seq, p, n, w);
  for (uint8_t i = 0; i < len; ++i) d.receive(w[i], t);
}

static void test_session_watchdog_and_scaling() {
  Device d(K, capture);
  Inputs in = {0, 0, 0, true, 0, 0};
  Outputs out;
  uint8_t hr[1] = {1};
  host_send(d, HELLO_REQUEST, 0, hr, 1, 0);
  std::vector<Frame> f = frames_sent();
  CHECK(f.size() == 1 && f[0].type == HELLO, "hello reply");
  uint8_t cfg[8];
  put_u16(cfg, 1); put_u16(cfg + 2, 16); put_u16(cfg + 4, 80); put_u16(cfg + 6, 200);
  host_send(d, CONFIG, 1, cfg, 8, 0);
  f = frames_sent();
  CHECK(f.size() == 1 && f[0].type == CONFIG_ACK && !memcmp(f[0].payload, cfg, 8), "ack");
  uint8_t en[1] = {1};
  host_send(d, ENABLE, 2, en, 1, 0);
  uint8_t cmd[4];
  put_u16(cmd, 0); put_u16(cmd + 2, uint16_t(int16_t(30000)));
  host_send(d, COMMAND, 3, cmd, 4, 0);
  d.tick(in, 5000, out);
  f = frames_sent();
  CHECK(f.size() == 1 && f[0].type == SAMPLE, "a sample per tick");
  CHECK(out.v2 == 0, "no motion before homing: %ld", (long)out.v2);
  // homing with a toy plant: q1 reaches its switch at once, r follows q2
  host_send(d, HOME, 4, nullptr, 0, 5000);
  double q2 = 0.0;  // rad
  double q1c = 2500.0;  // q1 [counts]; the switch is at count 1899 and below
  uint32_t t = 5000;
  uint8_t idx = 0;
  int32_t idx_raw = 0;
  int32_t q1_final = 0;
  for (int k = 0; k < 2000 && d.homing() != HOMED; ++k) {
    t += 5000;
    host_send(d, COMMAND, 5 + k, cmd, 4, t);    // keep-alive
    int32_t raw2 = int32_t(lround(q2 * 21008.403));
    int r_steps = int(lround(q2 / (6.283185307 / 1024)));
    int32_t raw1 = int32_t(floor(q1c));
    Inputs i2 = {raw1, raw2, uint16_t((r_steps + 1024) % 1024), raw1 <= 1899, idx, idx_raw};
    d.tick(i2, t, out);
    q1c += out.v1 * 0.005;
    q1_final = raw1;
    double q2n = q2 + out.v2 / 21008.403 * 0.005;
    if (floor(q2n * 21008.403 / 2000.0) != floor(q2 * 21008.403 / 2000.0) && q2n > q2) {
      ++idx;               // the index pulse, once per motor revolution
      idx_raw = int32_t(lround(floor(q2n * 21008.403 / 2000.0) * 2000.0));
    }
    q2 = q2n;
  }
  frames_sent();
  CHECK(d.homing() == HOMED, "homed, state %d", d.homing());
  CHECK(fabs(q2) < 0.002, "homed at the centre index, q2 %.4f", q2);
  CHECK(fabs(q1c - 1899.0) <= 1.0, "q1 homed onto its switch to a count: %.1f", q1c);
  (void)q1_final;
  host_send(d, COMMAND, 3000, cmd, 4, t);
  t += 5000;
  d.tick(in, t, out);
  CHECK(out.v2 == 420000, "setpoint clamped to the drive: %ld", (long)out.v2);
  f = frames_sent();
  CHECK(f.size() == 1 && (f[0].payload[14] & ST_SATURATED), "saturated bit");
  // silence: the watchdog stops the drives within STOP_WITHIN_MS and latches
  uint32_t last = t;
  while (d.enabled() && t - last < 200000) {
    t += 5000;
    d.tick(in, t, out);
  }
  CHECK(!d.enabled() && d.latched() && t - last <= STOP_WITHIN_MS * 1000UL,
        "watchdog after %lu us", (unsigned long)(t - last));
  CHECK(out.v2 == 0 && !out.drives_enabled, "drives stopped");
  host_send(d, COMMAND, 3001, cmd, 4, t);
  t += 5000;
  d.tick(in, t, out);
  CHECK(out.v2 == 0, "latched: a command does not move");
  host_send(d, ENABLE, 3002, en, 1, t);
  CHECK(d.enabled() && !d.latched(), "re-enabled");
  frames_sent();
}

// The reply to one CONFIG on a fresh device: -1 for CONFIG_ACK (the values echoed), else
// the BAD_CONFIG detail (the index of the refused field); -2 for anything else.
static int config_reply(uint16_t s1, uint16_t s2, uint16_t wd, uint16_t rate) {
  Device d(K, capture);
  uint8_t cfg[8];
  put_u16(cfg, s1); put_u16(cfg + 2, s2); put_u16(cfg + 4, wd); put_u16(cfg + 6, rate);
  host_send(d, CONFIG, 0, cfg, 8, 0);
  std::vector<Frame> f = frames_sent();
  if (f.size() != 1) return -2;
  if (f[0].type == CONFIG_ACK) return memcmp(f[0].payload, cfg, 8) ? -2 : -1;
  if (f[0].type == ERROR && f[0].payload[0] == ERR_BAD_CONFIG && f[0].payload[1] == CONFIG)
    return get_u16(f[0].payload + 2);
  return -2;
}

static void test_config_limits() {
  // power-on: the HELLO reports SAMPLE_RATE_DEFAULT; the watchdog is WATCHDOG_MS_DEFAULT
  Device d(K, capture);
  uint8_t hr[1] = {1};
  host_send(d, HELLO_REQUEST, 0, hr, 1, 0);
  std::vector<Frame> f = frames_sent();
  CHECK(f.size() == 1 && get_u16(f[0].payload + 17) == SAMPLE_RATE_DEFAULT &&
        d.sample_rate() == SAMPLE_RATE_DEFAULT && d.scale2() == SCALE_POWER_ON,
        "power-on rate %u", d.sample_rate());
  uint8_t en[1] = {1};
  host_send(d, ENABLE, 1, en, 1, 0);
  Inputs in = {0, 0, 0, true, 0, 0};
  Outputs out;
  uint32_t t = 0;
  while (d.enabled() && t < 2000000UL) d.tick(in, t += 1000, out);
  CHECK(d.latched() && t == WATCHDOG_MS_DEFAULT * 1000UL, "power-on watchdog at %lu us",
        (unsigned long)t);
  frames_sent();
  const uint16_t r = SAMPLE_RATE_DEFAULT;
  CHECK(config_reply(SCALE_MIN, SCALE_MIN, WATCHDOG_MS_MIN, r) == -1, "lowest values");
  CHECK(config_reply(0xFFFF, 0xFFFF, WATCHDOG_MS_MAX, r) == -1, "highest values");
  CHECK(config_reply(SCALE_MIN - 1, 16, 80, r) == 0, "scale1 below SCALE_MIN");
  CHECK(config_reply(1, SCALE_MIN - 1, 80, r) == 1, "scale2 below SCALE_MIN");
  CHECK(config_reply(1, 16, WATCHDOG_MS_MIN - 1, r) == 2, "watchdog below the range");
  CHECK(config_reply(1, 16, WATCHDOG_MS_MAX + 1, r) == 2, "watchdog above the range");
  // every rate 0 .. 2000 Hz: accepted exactly where sample_rate_accepted says so and the
  // default 115200 baud carries it (400 Hz and below)
  int accepted = 0, wrong = 0;
  for (uint32_t hz = 0; hz <= 2000; ++hz) {
    bool ok = sample_rate_accepted(uint16_t(hz)) && sample_rate_carried(uint16_t(hz), 115200UL);
    int want = ok ? -1 : 3;
    int got = config_reply(1, 16, 80, uint16_t(hz));
    accepted += want == -1;
    if (got != want) {
      ++wrong;
      printf("rate %lu Hz: reply %d, expected %d\n", (unsigned long)hz, got, want);
    }
  }
  CHECK(wrong == 0 && accepted == 5, "%d rates wrong, %d accepted", wrong, accepted);
  // a 1000000 baud link carries 1 kHz
  Device fast(K, capture, 1000000UL);
  uint8_t cfg[8];
  put_u16(cfg, 1); put_u16(cfg + 2, 16); put_u16(cfg + 4, 80); put_u16(cfg + 6, 1000);
  host_send(fast, CONFIG, 0, cfg, 8, 0);
  f = frames_sent();
  CHECK(f.size() == 1 && f[0].type == CONFIG_ACK, "1 kHz at 1000000 baud refused");
}

int main() {
  test_crc();
  test_vectors();
  test_bit_flips();
  test_split_and_garbage();
  test_format();
  test_scaling();
  test_session_watchdog_and_scaling();
  test_config_limits();
  printf("%d passed, %d failed\n", checks - failures, failures);
  return failures ? 1 : 0;
}
