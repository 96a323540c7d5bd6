// A synthetic AVR bench of wrist::Device (tests/native/device_bench.py builds it with the image's
// core objects and runs it in the PIL harness, functions timed by program counter): the device
// armed and running SMC on a trajectory of 10 ms targets on both axes (sent 13 points a message,
// as the host does), a camera sample before every tick, ticked back to back with MCU time
// advancing 1000 us a tick (no overruns, whatever the tick costs), the main loop's work between
// ticks (background(), draining the transmit ring, which encodes the telemetry).
#include <avr/io.h>
#include <stdint.h>

#include "device.h"
#include "frame.h"
#include "protocol_gen.h"

namespace {

namespace proto = wrist::proto;

wrist::Device g_dev;
uint8_t g_seq;
uint32_t g_now;

// as the AVR main loop does between ticks
void background() {
  if (g_dev.background_pending()) g_dev.background();
}

void drain() {
  while (g_dev.tx_pending()) (void)g_dev.tx_pop();
}

template <class M>
void send(const M& m) {
  uint8_t wire[proto::kMaxWire];
  const uint8_t n = wrist::encode_message(m, ++g_seq, wire);
  for (uint8_t i = 0; i < n; ++i) g_dev.rx_byte(wire[i], g_now);
  background();
  drain();
}

// A triangle wave of +-0.4 rad (angle16: 6554) with a 1.2 s period on one axis, a slower one on
// the other: nonzero slopes and accelerations at the turns.
int16_t wave(uint32_t t_ms, uint32_t period_ms, int16_t amp) {
  const uint32_t ph = t_ms % period_ms, half = period_ms / 2;
  const int32_t up = static_cast<int32_t>(ph < half ? ph : period_ms - ph);  // 0 .. half
  return static_cast<int16_t>(static_cast<int32_t>(amp) * (2 * up - static_cast<int32_t>(half)) /
                              static_cast<int32_t>(half));
}

uint32_t g_next_t;  // time of the next target to send

void send_targets() {
  proto::Targets m;
  m.t0_us = g_next_t;
  m.dt_us = 10000;
  m.points_count = 13;
  for (uint8_t i = 0; i < 13; ++i) {
    const uint32_t t_ms = (g_next_t - 1000000u) / 1000u + 10u * i;
    m.points[i].ulnar_radial = wave(t_ms, 1200, 6554);
    m.points[i].flexion_extension = wave(t_ms + 300, 2000, -4000);
  }
  g_next_t += 130000u;
  send(m);
}

}  // namespace

int main() {
  wrist::DeviceBoard b;
  b.board = static_cast<uint8_t>(proto::Board::kAvrMega2560);  // no storage, the generated defaults
  g_dev.init(b);
  g_now = 990000u;
  g_dev.tick(g_now);
  proto::Hello h;
  h.protocol_version = 1;
  send(h);
  send(proto::Arm{});
  g_next_t = 1000000u;
  send_targets();
  send_targets();
  proto::StartTrajectory s;
  s.controller = static_cast<uint8_t>(proto::Controller::kSmc);
  send(s);
  for (uint16_t k = 0; k < 1500; ++k) {
    g_now += 1000u;
    if (static_cast<int32_t>(g_next_t - g_now) < 200000) send_targets();
    proto::Feedback f;
    const wrist::TickOutput& o = g_dev.last_output();
    f.capture_us = g_now - 2000u;
    f.ulnar_radial = static_cast<int16_t>(o.theta[0].raw >> 14);
    f.flexion_extension = static_cast<int16_t>(o.theta[1].raw >> 14);
    f.quality = 255;
    send(f);
    g_dev.tick(g_now);
    background();
    drain();
  }
  PORTK = g_dev.state() == proto::State::kRunning ? 0x5A : 0xA5;  // (visible in a trace)
  for (;;) {
  }
}
