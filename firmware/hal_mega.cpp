// The vsaUT-II rig's wiring on an Arduino Mega 2560 (16 MHz). Change this file, and only
// this file, for a different wiring.
//
//   motor-1 encoder A/B   pins 2, 3     (PE4 INT4, PE5 INT5), 4x quadrature on interrupts
//   motor-2 encoder A/B   pins 19, 18   (PD2 INT2, PD3 INT3), 4x quadrature on interrupts
//   motor-2 index Z       pin 20        (PD1 INT1, rising edge)
//   q1 reference switch   pin 22        (PA0, active low, internal pull-up)
//   output encoder (AS5043-style SSI, 10 bit): CSn pin 53 (PB0), CLK pin 52 (PB1),
//                                          DO pin 50 (PB3)
//   timing pins           pin 13 (PB7) high while a sample is processed, pin 12 (PB6)
//                         high in the sampling interrupt
//   Elmo drives           Serial2 (motor 1), Serial3 (motor 2), 115200 baud, the SimplIQ
//                         command set: "MO=1;" motor on, "JV=<counts/s>;BG;" jog velocity,
//                         "ST;MO=0;" stop and motor off
//   host                  Serial (USB), VSS_BAUD
//
// The sample clock is Timer1 in CTC mode (prescaler 8: 0.5 us per count); its interrupt
// latches both counters and reads the output encoder, the sampling instant.
#include <Arduino.h>
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <string.h>

#include "hal.h"

namespace {
volatile int32_t count1 = 0, count2 = 0;
volatile uint8_t prev1 = 0, prev2 = 0;
volatile uint8_t index_events = 0;
volatile int32_t index_raw = 0;
volatile bool pending = false;
volatile uint32_t tick_us = 0;          // device time of the last timer tick [us]
volatile uint16_t period_us = 5000;
vss::Inputs latched;
uint32_t latched_time = 0;
int32_t last_v1 = 0x7FFFFFFF, last_v2 = 0x7FFFFFFF;
bool last_enabled = false;

// +1 / -1 / 0 for (previous AB << 2 | new AB)
const int8_t QUAD[16] = {0, -1, 1, 0, 1, 0, 0, -1, -1, 0, 0, 1, 0, 1, -1, 0};

uint16_t read_ssi() {
  PORTB &= ~_BV(PB0);                    // CSn low: the encoder latches its angle
  uint16_t w = 0;
  for (uint8_t i = 0; i < 16; ++i) {
    PORTB &= ~_BV(PB1);
    PORTB |= _BV(PB1);                   // data valid after the rising edge
    w = (w << 1) | ((PINB >> PB3) & 1);
  }
  PORTB |= _BV(PB0);
  return w >> 6;                         // D9..D0; the 6 status bits are dropped
}

void drive_write(HardwareSerial &port, int32_t v, bool enabled, bool enabled_changed) {
  char line[24] = "JV=";
  if (enabled_changed && !enabled) {
    port.print("ST;MO=0;");
    return;
  }
  if (enabled_changed) port.print("MO=1;");
  if (!enabled) return;
  if (port.availableForWrite() < 20) return;   // busy: the next sample sends the newest
  char *end = vss::format_i32(line + 3, v);
  memcpy(end, ";BG;", 5);
  port.print(line);
}
}  // namespace

ISR(INT4_vect) {
  uint8_t s = (PINE >> 4) & 3;
  count1 += QUAD[(prev1 << 2) | s];
  prev1 = s;
}
ISR(INT5_vect, ISR_ALIASOF(INT4_vect));
ISR(INT2_vect) {
  uint8_t s = (PIND >> 2) & 3;
  count2 += QUAD[(prev2 << 2) | s];
  prev2 = s;
}
ISR(INT3_vect, ISR_ALIASOF(INT2_vect));
ISR(INT1_vect) {
  index_raw = count2;
  ++index_events;
}

ISR(TIMER1_COMPA_vect) {
  PORTB |= _BV(PB6);                     // timing pin: the sampling interrupt
  tick_us += period_us;
  latched.q1_raw = count1;
  latched.q2_raw = count2;
  latched.r_raw = read_ssi();
  latched.q1_switch = !(PINA & _BV(PA0));
  latched.index_events = index_events;
  latched.index_raw = index_raw;
  latched_time = tick_us;
  pending = true;
  PORTB &= ~_BV(PB6);
}

void hal_set_sample_rate(uint16_t hz) {
  uint8_t sreg = SREG;
  cli();
  // the device time runs on: the part of the old period already elapsed is kept (a tick
  // that is due but not yet serviced counts in full, its sample is skipped)
  if (TIFR1 & _BV(OCF1A)) {
    tick_us += period_us;
    TIFR1 = _BV(OCF1A);
  } else {
    tick_us += TCNT1 / 2;
  }
  period_us = 1000000UL / hz;
  TCCR1A = 0;
  TCCR1B = _BV(WGM12) | _BV(CS11);       // CTC, clk/8
  OCR1A = uint16_t(2000000UL / hz - 1);
  TCNT1 = 0;
  TIMSK1 |= _BV(OCIE1A);
  SREG = sreg;
}

void hal_begin(uint16_t sample_rate) {
  Serial.begin(VSS_BAUD);
  Serial2.begin(115200);
  Serial3.begin(115200);
  DDRB |= _BV(PB0) | _BV(PB1) | _BV(PB6) | _BV(PB7);
  DDRB &= ~_BV(PB3);
  PORTB |= _BV(PB0) | _BV(PB1);
  DDRA &= ~_BV(PA0);
  PORTA |= _BV(PA0);                      // pull-up: the switch pulls to ground
  DDRE &= ~(_BV(PE4) | _BV(PE5));
  DDRD &= ~(_BV(PD1) | _BV(PD2) | _BV(PD3));
  prev1 = (PINE >> 4) & 3;
  prev2 = (PIND >> 2) & 3;
  EICRB = _BV(ISC40) | _BV(ISC50);        // INT4, INT5: any edge
  EICRA = _BV(ISC20) | _BV(ISC30) | _BV(ISC11) | _BV(ISC10);   // INT2/3 any, INT1 rising
  EIFR = 0xFF;
  EIMSK |= _BV(INT1) | _BV(INT2) | _BV(INT3) | _BV(INT4) | _BV(INT5);
  TCCR3B = TCCR4B = TCCR5B = 0;           // the core's PWM timers: not used, stopped
  hal_set_sample_rate(sample_rate);
}

bool hal_take_sample(vss::Inputs &in, uint32_t &time_us) {
  if (!pending) return false;
  cli();
  in = latched;
  time_us = latched_time;
  pending = false;
  sei();
  return true;
}

uint32_t hal_time_us() {
  // the last tick plus the timer count since (0.5 us per count); a compare that is due but
  // not yet serviced adds its period
  uint8_t sreg = SREG;
  cli();
  uint32_t t = tick_us;
  uint16_t c = TCNT1;
  if (TIFR1 & _BV(OCF1A)) {
    t += period_us;
    c = TCNT1;
  }
  SREG = sreg;
  return t + c / 2;
}

int hal_host_read() { return Serial.read(); }

void hal_host_write(const uint8_t *data, uint8_t len) { Serial.write(data, len); }

void hal_drives(int32_t v1, int32_t v2, bool enabled) {
  bool changed = enabled != last_enabled;
  if (changed || v1 != last_v1) drive_write(Serial2, v1, enabled, changed);
  if (changed || v2 != last_v2) drive_write(Serial3, v2, enabled, changed);
  last_v1 = v1;
  last_v2 = v2;
  last_enabled = enabled;
}

void hal_busy(bool on) {
  if (on) PORTB |= _BV(PB7);
  else PORTB &= ~_BV(PB7);
}

void hal_idle() {
  // sleep (idle mode) until the next interrupt when nothing is waiting: the sample timer,
  // a received byte, an encoder edge or millis() wake it
  cli();
  if (!pending && !Serial.available()) {
    set_sleep_mode(SLEEP_MODE_IDLE);
    sleep_enable();
    sei();
    sleep_cpu();
    sleep_disable();
  }
  sei();
}
