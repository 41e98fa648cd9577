/*
 * vss_sim: the vss_ros firmware in simavr, with the rig around it.
 *
 *   vss_sim FIRMWARE.elf --link PATH [--index-glitches N] [--wall-stiffness KW]
 *           [--stats-every S]
 *
 * The ATmega2560 runs the built ELF at 16 MHz, paced to real time. Its host UART (USART0)
 * is a pseudo-terminal (simavr's uart_pty part); PATH is made a symlink to it, so the
 * bridge opens one path of the test's own. Around the AVR a small model of the rig (the
 * pin map of hal_mega.cpp):
 *   - the two Elmo drives read their SimplIQ commands from USART2 / USART3 ("MO=1;",
 *     "JV=<counts/s>;BG;", "ST;MO=0;") and follow them with a 4 ms lag;
 *   - q1 (pivot, 1e-5 m/count) and q2 (2000 counts per motor revolution, gear 66) drive
 *     4x quadrature signals on INT4/5 and INT2/3 (one edge per encoder every 25 us at most,
 *     i.e. up to 40 000 counts/s; faster motion is delivered late, not lost), the motor-2
 *     index pulse on INT1 once per revolution, the q1 reference switch on PA0;
 *   - the output: J r'' = tau_s - Dvsa r' - tau_w with the exact spring torque
 *     (K0 / 2) sin(2 (q2 - r)), a unilateral Kelvin-Voigt wall (the bundled rig file's
 *     values), read by the firmware through an AS5043-style SSI slave (10 bit, CSn/CLK/DO);
 *   - --index-glitches N: the first N index searches see a spurious index pulse (noise on
 *     the Z line), so the homing ends off-centre and the bridge must home again.
 * Timing: the firmware raises PB7 while it processes a sample and PB6 in its sampling
 * interrupt; the harness counts those cycles and prints, every --stats-every seconds and
 * at exit, cycles per sample (mean / max) and the busy share of the period.
 */
#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "avr_extint.h"
#include "avr_ioport.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_irq.h"
#include "sim_time.h"
#include "uart_pty.h"

#define F_CPU 16000000UL
#define STEP_US 25

/* the rig (config/vsaut2.yaml) */
static const double K_SPRING = 30000.0, L_PIVOT = 0.05, J_OUT = 0.0108, D_OUT = 0.012;
static const double LEVER = 0.2, XW0 = 0.01, Q1_MIN = 0.0145, Q1_MAX = 0.047;
static const double Q1_PER_COUNT = 1e-5, Q2_PER_COUNT = 4.76e-5, TAU_DRIVE = 0.004;
static const double Q1_SWITCH = 0.01899;   /* the reference switch: count 1899 */
static double wall_k = 1000.0, wall_d = 2.0;

static avr_t *avr;
static uart_pty_t pty;
static volatile sig_atomic_t stop_flag = 0;
static char link_path[512];

/* model state */
static double q1 = 0.025, v1 = 0.0, q2 = 0.03, v2 = 0.0, r = 0.03, rd = 0.0;
static double jv1 = 0.0, jv2 = 0.0;           /* commanded counts/s */
static int mo1 = 0, mo2 = 0;                  /* motor on */
static long e1, e2;                           /* counts emitted on the encoder lines */
static int index_high = 0, glitches = 0, glitch_armed = 0;
static avr_irq_t *pin_a1, *pin_b1, *pin_a2, *pin_b2, *pin_z, *pin_sw, *pin_do;

/* SSI slave */
static int ssi_cs = 1, ssi_bit = 0;
static uint16_t ssi_word = 0;

/* timing */
static uint64_t busy_start = 0, busy_sum = 0, busy_max = 0, busy_n = 0;
static uint64_t isr_start = 0, isr_sum = 0, isr_max = 0, isr_n = 0;
static double stats_every = 0.0, next_stats = 0.0;
static struct timespec wall0;

static const int GRAY[4] = {0, 2, 3, 1};     /* count mod 4 -> (B << 1 | A) */

static void on_signal(int sig) { (void)sig; stop_flag = 1; }
static double last_host_byte = -1.0;   /* simulated time of the last byte from the host */

static double wall_seconds(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (t.tv_sec - wall0.tv_sec) + 1e-9 * (t.tv_nsec - wall0.tv_nsec);
}

static double sim_seconds(void) { return (double)avr->cycle / F_CPU; }

/* the Elmo drives: a tiny SimplIQ parser per UART */
typedef struct { char buf[32]; int n; int axis; } elmo_t;
static elmo_t elmo[2] = {{{0}, 0, 1}, {{0}, 0, 2}};

static void elmo_command(elmo_t *e) {
  e->buf[e->n] = 0;
  double *jv = e->axis == 1 ? &jv1 : &jv2;
  int *mo = e->axis == 1 ? &mo1 : &mo2;
  if (!strncmp(e->buf, "JV=", 3)) *jv = atof(e->buf + 3);
  else if (!strcmp(e->buf, "MO=1")) *mo = 1;
  else if (!strcmp(e->buf, "MO=0")) {
    if (*mo && e->axis == 2)
      fprintf(stderr, "vss_sim: drives off at %.4f s, %.1f ms after the last byte from the "
              "host\n", (double)avr->cycle / 16e6, 1e3 * ((double)avr->cycle / 16e6 -
              last_host_byte));
    *mo = 0;
    *jv = 0.0;
  }
  else if (!strcmp(e->buf, "ST")) *jv = 0.0;
}

static void elmo_byte(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  elmo_t *e = (elmo_t *)param;
  if (value == ';' || value == '\r') {
    elmo_command(e);
    e->n = 0;
  } else if (e->n < (int)sizeof(e->buf) - 1) {
    e->buf[e->n++] = (char)value;
  }
}

static void ssi_cs_changed(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq; (void)param;
  if (ssi_cs && !value) {          /* CSn falling: latch the angle */
    long raw = lround(r / (2.0 * M_PI / 1024.0));
    raw = ((raw % 1024) + 1024) % 1024;
    ssi_word = (uint16_t)((raw << 6) | 0x20);   /* D9..D0, OCF = 1 */
    ssi_bit = 0;
  }
  ssi_cs = value != 0;
}

static void ssi_clk_changed(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq; (void)param;
  if (!ssi_cs && value && ssi_bit < 16) {   /* rising edge: the next bit, MSB first */
    avr_raise_irq(pin_do, (ssi_word >> (15 - ssi_bit)) & 1);
    ++ssi_bit;
  }
}

static void busy_changed(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  int isr = param != NULL;
  if (value) {
    *(isr ? &isr_start : &busy_start) = avr->cycle;
    return;
  }
  uint64_t d = avr->cycle - (isr ? isr_start : busy_start);
  if (isr) {
    isr_sum += d; ++isr_n; if (d > isr_max) isr_max = d;
  } else {
    busy_sum += d; ++busy_n; if (d > busy_max) busy_max = d;
  }
}

static void print_stats(void) {
  if (!busy_n) return;
  double per = (double)busy_sum / busy_n, isr = isr_n ? (double)isr_sum / isr_n : 0.0;
  double period = isr_n > 1 ? (double)avr->cycle / isr_n : 0.0;
  fprintf(stderr, "vss_sim: %llu samples; per sample %.0f cycles (max %llu) processing + "
          "%.0f (max %llu) in the sampling interrupt = %.1f us at 16 MHz; period %.0f "
          "cycles: %.1f %% busy; simulated %.2f s in %.2f s wall\n",
          (unsigned long long)busy_n, per, (unsigned long long)busy_max, isr,
          (unsigned long long)isr_max, (per + isr) / 16.0, period,
          period > 0 ? 100.0 * (per + isr) / period : 0.0, sim_seconds(), wall_seconds());
}

static void encoder_step(long *e, long target, avr_irq_t *a, avr_irq_t *b, int with_index) {
  if (*e == target) return;
  *e += target > *e ? 1 : -1;
  int g = GRAY[((*e % 4) + 4) % 4];
  avr_raise_irq(a, g & 1);
  avr_raise_irq(b, (g >> 1) & 1);
  if (with_index && *e % 2000 == 0 && target > *e - 1) {
    avr_raise_irq(pin_z, 1);
    index_high = 1;
  }
}

static avr_cycle_count_t model_step(avr_t *a, avr_cycle_count_t when, void *param) {
  (void)a; (void)param;
  const double dt = STEP_US * 1e-6;
  if (index_high) { avr_raise_irq(pin_z, 0); index_high = 0; }
  /* drives: velocity loops with a first-order lag */
  double u1 = mo1 ? jv1 * Q1_PER_COUNT : 0.0, u2 = mo2 ? jv2 * Q2_PER_COUNT : 0.0;
  double k = dt / TAU_DRIVE;
  v1 += k * (u1 - v1);
  v2 += k * (u2 - v2);
  q1 += v1 * dt;
  if (q1 < Q1_MIN) q1 = Q1_MIN;
  if (q1 > Q1_MAX) q1 = Q1_MAX;
  q2 += v2 * dt;
  /* output: exact spring, unilateral wall, semi-implicit Euler */
  double k0 = 2.0 * K_SPRING * L_PIVOT * L_PIVOT * pow((L_PIVOT - q1) / q1, 2.0);
  double tau = 0.5 * k0 * sin(2.0 * (q2 - r)) - D_OUT * rd;
  double delta = r * LEVER - XW0;
  if (delta > 0.0) {
    double f = wall_k * delta + wall_d * LEVER * rd;
    if (f > 0.0) tau -= f * LEVER;
  }
  rd += dt * tau / J_OUT;
  r += dt * rd;
  /* sensors */
  encoder_step(&e1, (long)floor(q1 / Q1_PER_COUNT), pin_a1, pin_b1, 0);
  long before = e2;
  encoder_step(&e2, (long)floor(q2 / Q2_PER_COUNT), pin_a2, pin_b2, 1);
  if (glitches > 0) {              /* noise on Z during an index search */
    if (r < -0.04) glitch_armed = 1;
    if (glitch_armed && v2 > 0.0 && r > -0.035 && e2 != before) {
      avr_raise_irq(pin_z, 1);
      index_high = 1;
      glitch_armed = 0;
      --glitches;
    }
  }
  avr_raise_irq(pin_sw, q1 <= Q1_SWITCH ? 0 : 1);      /* active low */
  /* pace to real time */
  double ahead = sim_seconds() - wall_seconds();
  if (ahead > 0.002) {
    struct timespec ts = {0, (long)(ahead * 1e9)};
    nanosleep(&ts, NULL);
  }
  if (stats_every > 0.0 && sim_seconds() >= next_stats) {
    print_stats();
    next_stats += stats_every;
  }
  return when + avr_usec_to_cycles(avr, STEP_US);
}

/* simavr's raw sleep usleep()s each sleep in real time; model_step paces instead (one
 * usleep per 25 us step would run far slower than real time) */
static void sleep_fast(avr_t *a, avr_cycle_count_t how_long) { (void)a; (void)how_long; }

static avr_irq_t *pin(char port, int n) {
  return avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(port), n);
}

static void host_byte(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq; (void)value; (void)param;
  last_host_byte = sim_seconds();
}

static void connect_elmo(char uart, elmo_t *e) {
  uint32_t f = 0;
  avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS(uart), &f);
  f &= ~AVR_UART_FLAG_STDIO;
  avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS(uart), &f);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ(uart), UART_IRQ_OUTPUT),
                          elmo_byte, e);
}

int main(int argc, char **argv) {
  setvbuf(stdout, NULL, _IOLBF, 0);
  const char *elf = NULL;
  const char *link = NULL;
  for (int i = 1; i < argc; ++i) {
    if (!strcmp(argv[i], "--link") && i + 1 < argc) link = argv[++i];
    else if (!strcmp(argv[i], "--index-glitches") && i + 1 < argc) glitches = atoi(argv[++i]);
    else if (!strcmp(argv[i], "--wall-stiffness") && i + 1 < argc) wall_k = atof(argv[++i]);
    else if (!strcmp(argv[i], "--stats-every") && i + 1 < argc) stats_every = atof(argv[++i]);
    else if (argv[i][0] != '-') elf = argv[i];
    else { fprintf(stderr, "vss_sim: unknown option %s\n", argv[i]); return 2; }
  }
  if (!elf || !link) {
    fprintf(stderr, "usage: vss_sim FIRMWARE.elf --link PATH [--index-glitches N] "
            "[--wall-stiffness KW] [--stats-every S]\n");
    return 2;
  }
  elf_firmware_t fw;
  memset(&fw, 0, sizeof fw);
  if (elf_read_firmware(elf, &fw)) {
    fprintf(stderr, "vss_sim: cannot read %s\n", elf);
    return 2;
  }
  avr = avr_make_mcu_by_name("atmega2560");
  if (!avr) { fprintf(stderr, "vss_sim: simavr has no atmega2560\n"); return 2; }
  avr_init(avr);
  avr_load_firmware(avr, &fw);
  avr->frequency = F_CPU;
  avr->log = 0;
  avr->sleep = sleep_fast;

  /* the firmware uses edge-triggered external interrupts only; simavr's emulation of the
   * reset-default low-level mode polls every low pin every cycle, even after the mode
   * changed, which would make the simulation 2.3 times slower than real time */
  for (uint8_t i = 0; i < 8; ++i) avr_extint_set_strict_lvl_trig(avr, i, 0);
  uart_pty_init(avr, &pty);
  uart_pty_connect(&pty, '0');
  snprintf(link_path, sizeof link_path, "%s", link);
  unlink(link_path);
  if (symlink(pty.port[0].slavename, link_path) != 0) {
    fprintf(stderr, "vss_sim: cannot make %s: %s\n", link_path, strerror(errno));
    return 2;
  }
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT),
                          host_byte, NULL);
  connect_elmo('2', &elmo[0]);
  connect_elmo('3', &elmo[1]);

  pin_a1 = pin('E', 4); pin_b1 = pin('E', 5);
  pin_a2 = pin('D', 2); pin_b2 = pin('D', 3);
  pin_z = pin('D', 1); pin_sw = pin('A', 0); pin_do = pin('B', 3);
  avr_irq_register_notify(pin('B', 0), ssi_cs_changed, NULL);
  avr_irq_register_notify(pin('B', 1), ssi_clk_changed, NULL);
  avr_irq_register_notify(pin('B', 7), busy_changed, NULL);
  avr_irq_register_notify(pin('B', 6), busy_changed, (void *)1);
  e1 = (long)floor(q1 / Q1_PER_COUNT);
  e2 = (long)floor(q2 / Q2_PER_COUNT);
  int g1 = GRAY[((e1 % 4) + 4) % 4], g2 = GRAY[((e2 % 4) + 4) % 4];
  avr_raise_irq(pin_a1, g1 & 1); avr_raise_irq(pin_b1, g1 >> 1);
  avr_raise_irq(pin_a2, g2 & 1); avr_raise_irq(pin_b2, g2 >> 1);
  avr_raise_irq(pin_z, 0);
  avr_raise_irq(pin_sw, 1);


  signal(SIGINT, on_signal);
  signal(SIGTERM, on_signal);
  clock_gettime(CLOCK_MONOTONIC, &wall0);
  next_stats = stats_every;
  avr_cycle_timer_register_usec(avr, STEP_US, model_step, NULL);
  printf("vss_sim: firmware %s on %s (link %s)\n", elf, pty.port[0].slavename, link_path);
  fflush(stdout);

  int state = cpu_Running;
  while (!stop_flag && state != cpu_Done && state != cpu_Crashed)
    state = avr_run(avr);
  print_stats();
  unlink(link_path);
  /* no uart_pty_stop(): joining its thread can hang; exiting ends it */
  if (state == cpu_Crashed) {
    fprintf(stderr, "vss_sim: the firmware crashed at pc 0x%x\n", avr->pc);
    return 1;
  }
  return 0;
}
