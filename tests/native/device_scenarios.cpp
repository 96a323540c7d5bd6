// Randomised scenarios through wrist::Device (native), for comparing two builds of the device
// bit for bit (tests/test_device_equivalence.py builds this against the current firmware/core and
// against a baseline commit's, and compares the outputs).
//
//   device_scenarios FIRST COUNT [BG]   one line per scenario: "seed ticks hash"; BG: 0 never
//                                        call background(), 1 after every tick and frame, 2 at
//                                        random (default 1)
//   device_scenarios dump SEED [BG]     every tick's reference, output and transmitted bytes
//
// Per tick the hash takes the reference the controller saw (pos, vel, acc of both axes), the
// controller's output, the step targets, the state, and every byte the device transmitted.
// The reference is private; this harness reads it (last_ref_) through the define below.
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define private public  // last_ref_ (test harness only)
#include "device.h"
#undef private
#include "frame.h"
#include "protocol_gen.h"

namespace {

namespace proto = wrist::proto;

struct Rng {
  uint64_t s;
  uint32_t next() {
    s ^= s << 13;
    s ^= s >> 7;
    s ^= s << 17;
    return static_cast<uint32_t>(s >> 11);
  }
  uint32_t below(uint32_t n) { return next() % n; }
  bool chance(uint32_t percent) { return below(100) < percent; }
  int32_t range(int32_t lo, int32_t hi) { return lo + static_cast<int32_t>(below(static_cast<uint32_t>(hi - lo + 1))); }
};

struct Hash {
  uint64_t h = 1469598103934665603ull;
  void byte(uint8_t b) {
    h ^= b;
    h *= 1099511628211ull;
  }
  void u32(uint32_t v) {
    for (int i = 0; i < 4; ++i) byte(static_cast<uint8_t>(v >> (8 * i)));
  }
};

struct Runner {
  wrist::Device dev;
  Rng rng;
  Hash hash;
  bool dump;
  int bg;  // 0 never, 1 always, 2 at random
  uint8_t seq = 0;
  uint32_t now = 0;
  uint32_t last_t = 0;   // the last target time sent
  uint16_t last_dt = 10000;
  int16_t last_a[2] = {0, 0};
  uint32_t ticks = 0;

  void background() {
    if (bg == 1 || (bg == 2 && rng.chance(50))) dev.background();
  }
  void drain() {
    uint8_t buf[64];
    for (;;) {
      const uint16_t n = dev.tx_read(buf, sizeof buf);
      if (n == 0) break;
      for (uint16_t i = 0; i < n; ++i) {
        hash.byte(buf[i]);
        if (dump) printf("%02x", buf[i]);
      }
    }
  }
  template <class M>
  void send(const M& m) {
    uint8_t wire[proto::kMaxWire];
    const uint8_t n = wrist::encode_message(m, ++seq, wire);
    for (uint8_t i = 0; i < n; ++i) dev.rx_byte(wire[i], now);
    background();
    if (dump) printf("rx %u ", static_cast<unsigned>(M::kId));
    drain();
    if (dump) printf("\n");
  }
  void tick() {
    dev.tick(now);
    ++ticks;
    background();
    const wrist::TickOutput& o = dev.last_output();
    for (int a = 0; a < wrist::kAxes; ++a) {
      const wrist::AxisRef& r = dev.last_ref_[a];
      hash.u32(static_cast<uint32_t>(r.pos.raw));
      hash.u32(static_cast<uint32_t>(r.vel.raw));
      hash.u32(static_cast<uint32_t>(r.ff.raw));
      hash.u32(static_cast<uint32_t>(o.force[a].raw));
      hash.u32(static_cast<uint32_t>(o.sigma[a].raw));
      hash.u32(static_cast<uint32_t>(o.theta[a].raw));
      hash.u32(static_cast<uint32_t>(o.omega[a].raw));
      if (dump)
        printf("t %u ref %ld %ld %ld th %ld ", static_cast<unsigned>(now), static_cast<long>(r.pos.raw),
               static_cast<long>(r.vel.raw), static_cast<long>(r.ff.raw), static_cast<long>(o.theta[a].raw));
    }
    for (int m = 0; m < wrist::kMotors; ++m) {
      hash.u32(static_cast<uint32_t>(dev.steps()[m]));
      hash.u32(static_cast<uint32_t>(o.tension[m].raw));
    }
    hash.byte(static_cast<uint8_t>(dev.state()));
    hash.u32(dev.faults());
    hash.u32(dev.targets_buffered());
    hash.byte(dev.drivers_enabled() ? 1 : 0);
    if (dump) printf("st %u f %u n %u tx ", static_cast<unsigned>(dev.state()), dev.faults(), dev.targets_buffered());
    drain();
    if (dump) printf("\n");
  }

  int16_t angle() {
    if (rng.chance(3)) return static_cast<int16_t>(rng.range(-16000, 16000));  // some out of range
    return static_cast<int16_t>(rng.range(-14000, 14000));
  }
  int16_t near(int16_t a) {
    const int32_t v = a + rng.range(-600, 600);
    return static_cast<int16_t>(v > 14000 ? 14000 : (v < -14000 ? -14000 : v));
  }
  void targets() {
    proto::Targets m;
    m.points_count = static_cast<uint8_t>(rng.chance(20) ? rng.range(1, 3) : rng.range(4, 13));
    const uint32_t r = rng.below(100);
    if (r < 55) m.dt_us = last_dt;
    else if (r < 75) m.dt_us = 10000;
    else if (r < 85) m.dt_us = static_cast<uint16_t>(rng.range(1, 2500));
    else if (r < 98) m.dt_us = static_cast<uint16_t>(rng.range(1, 65535));
    else m.dt_us = 0;
    const uint32_t g = rng.below(100);
    if (g < 60) m.t0_us = last_t + m.dt_us;  // contiguous
    else if (g < 75) m.t0_us = last_t + static_cast<uint32_t>(rng.range(1, 40000));
    else if (g < 82) m.t0_us = last_t + static_cast<uint32_t>(rng.range(400000, 1500000));  // T > 2^19
    else if (g < 92) m.t0_us = now + static_cast<uint32_t>(rng.range(-20000, 60000));
    else m.t0_us = last_t;  // not after the buffered ones
    const bool smooth = rng.chance(70);
    for (uint8_t i = 0; i < m.points_count; ++i) {
      const int16_t a = smooth ? near(last_a[0]) : angle(), b = smooth ? near(last_a[1]) : angle();
      m.points[i].ulnar_radial = a;
      m.points[i].flexion_extension = b;
      last_a[0] = a;
      last_a[1] = b;
    }
    send(m);
    last_t = m.t0_us + static_cast<uint32_t>(m.dt_us) * (m.points_count - 1u);
    if (m.dt_us) last_dt = m.dt_us;
  }
  void feedback() {
    proto::Feedback f;
    const wrist::TickOutput& o = dev.last_output();
    f.capture_us = now - static_cast<uint32_t>(rng.range(0, 3000));
    f.ulnar_radial = static_cast<int16_t>((o.theta[0].raw >> 14) + rng.range(-50, 50));
    f.flexion_extension = static_cast<int16_t>((o.theta[1].raw >> 14) + rng.range(-50, 50));
    f.quality = static_cast<uint8_t>(rng.chance(95) ? 255 : rng.below(256));
    send(f);
  }
  void command() {
    const uint32_t r = rng.below(100);
    if (r < 25) {
      send(proto::Arm{});
    } else if (r < 55) {
      proto::StartTrajectory s;
      s.controller = static_cast<uint8_t>(rng.chance(60) ? 1 : rng.below(5));
      send(s);
    } else if (r < 70) {
      send(proto::Stop{});
    } else if (r < 78) {
      send(proto::Disarm{});
    } else if (r < 84) {
      send(proto::Estop{});
    } else if (r < 94) {
      proto::ClearFault c;
      c.mask = 0xFFFF;
      send(c);
    } else {
      proto::Ping p;
      p.host_time_us = rng.next();
      send(p);
    }
  }

  void run(uint64_t seed) {
    rng.s = seed * 0x9E3779B97F4A7C15ull + 12345u;
    for (int i = 0; i < 4; ++i) rng.next();
    // value-initialised (no storage, the generated defaults): the same with the baseline's
    // DeviceBoard, which has no member defaults
    wrist::DeviceBoard b{};
    b.mcu_clock_hz = 16000000u;
    b.board = static_cast<uint8_t>(proto::Board::kNative);
    dev.init(b);
    now = rng.chance(20) ? 0xFFFFFFFFu - static_cast<uint32_t>(rng.range(0, 3000000)) : rng.next() % 1000000u * 1000u;
    last_t = now;
    proto::Hello h;
    h.protocol_version = proto::kProtocolVersion;
    send(h);
    send(proto::Arm{});
    const int n = 1500 + static_cast<int>(rng.below(2500));
    const uint32_t p_targets = rng.range(2, 12), p_cmd = rng.range(1, 4);
    bool first = true;
    for (int k = 0; k < n; ++k) {
      if (first && k == 5) {
        targets();
        targets();
        proto::StartTrajectory s;
        s.controller = 1;
        send(s);
        first = false;
      }
      if (rng.below(1000) < p_targets * 10) targets();
      if (rng.below(1000) < p_cmd) command();
      if (rng.chance(90)) feedback();
      else if (rng.chance(20)) send(proto::Ping{now});
      tick();
      const uint32_t s = rng.below(1000);
      now += s < 985 ? 1000u : (s < 995 ? 1000u * static_cast<uint32_t>(rng.range(2, 5)) : static_cast<uint32_t>(rng.range(1, 3000)));
    }
  }
};

}  // namespace

int main(int argc, char** argv) {
  if (argc >= 3 && strcmp(argv[1], "dump") == 0) {
    Runner* r = new Runner;
    r->dump = true;
    r->bg = argc > 3 ? atoi(argv[3]) : 1;
    r->run(strtoull(argv[2], nullptr, 10));
    delete r;
    return 0;
  }
  if (argc < 3) {
    fprintf(stderr, "usage: device_scenarios FIRST COUNT [BG] | dump SEED [BG]\n");
    return 2;
  }
  const uint64_t first = strtoull(argv[1], nullptr, 10), count = strtoull(argv[2], nullptr, 10);
  const int bg = argc > 3 ? atoi(argv[3]) : 1;
  for (uint64_t s = first; s < first + count; ++s) {
    Runner* r = new Runner;  // (a Device is not assignable)
    r->dump = false;
    r->bg = bg;
    r->run(s);
    printf("%llu %u %016llx\n", static_cast<unsigned long long>(s), static_cast<unsigned>(r->ticks),
           static_cast<unsigned long long>(r->hash.h));
    delete r;
  }
  return 0;
}
