// Differential check: the same random command streams (runs: set_param, arm, targets bursts,
// start_trajectory with every controller, stop, disarm, estop, clear_fault, duplicates, param
// load/save, hello/ping, bad frames), camera feedback, 1 ms ticks (some skipped), background()
// calls and rx chunking to two wrist::Device builds; after every step the transmitted bytes
// (every reply, error, detail, telemetry with the reference) and the device's state (snap) must be
// equal. Usage: device_diff [seeds] [steps]
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "frame.h"
#include "protocol_gen.h"

#define DECL(S)                                          \
  void S##init(uint8_t);                                 \
  void S##rx(const uint8_t*, uint8_t, uint32_t);         \
  void S##tick(uint32_t);                                \
  void S##overrun();                                     \
  bool S##bg_pending();                                  \
  void S##bg();                                          \
  uint16_t S##tx(uint8_t*, uint16_t);                    \
  size_t S##snap(uint8_t*);
DECL(old_)
DECL(new_)

namespace {
namespace proto = wrist::proto;
uint64_t rs;
uint32_t rnd() {
  rs ^= rs << 13;
  rs ^= rs >> 7;
  rs ^= rs << 17;
  return static_cast<uint32_t>(rs >> 11);
}
uint32_t below(uint32_t n) { return rnd() % n; }
bool chance(uint32_t pct) { return below(100) < pct; }

uint8_t seq = 0;
uint8_t last_frame[300];
uint8_t last_len = 0;
long mismatches = 0, frames_sent = 0, compared = 0;
long in_state[4] = {0, 0, 0, 0};  // ticks by state (idle, armed, running, fault): the coverage
uint32_t now = 0;
bool clean = false;  // half the seeds: a well-behaved host and camera (long runs, few faults)

void feed(const uint8_t* w, uint16_t n) {
  uint16_t at = 0;
  while (at < n) {
    uint16_t k = static_cast<uint16_t>(1 + below(40));
    if (k > n - at) k = static_cast<uint16_t>(n - at);
    old_rx(w + at, static_cast<uint8_t>(k), now);
    new_rx(w + at, static_cast<uint8_t>(k), now);
    at = static_cast<uint16_t>(at + k);
  }
}
void frame(uint8_t id, const uint8_t* payload, uint8_t len) {
  uint8_t w[300];
  const uint8_t n = wrist::encode_frame(id, seq++, payload, len, w);
  if (n == 0) return;
  if (!clean && chance(3)) w[1 + below(n - 2)] ^= static_cast<uint8_t>(1 + below(255));  // a damaged frame
  memcpy(last_frame, w, n);
  last_len = n;
  ++frames_sent;
  feed(w, n);
}
template <class M>
void send(const M& m) {
  uint8_t p[proto::kMaxPayload];
  const uint8_t len = encode(m, p);
  if (len == proto::kEncodeError) return;
  frame(M::kId, p, len);
}

const uint16_t kIds[] = {0x0101, 0x0102, 0x0103, 0x0111, 0x0112, 0x0113, 0x0121, 0x0122, 0x0123, 0x0124, 0x0131,
                         0x0132, 0x0133, 0x0134, 0x0201, 0x0202, 0x0203, 0x0204, 0x0205, 0x0206, 0x0301, 0x0302,
                         0x0303, 0x0401, 0x0402, 0x0403, 0x0501, 0x0502, 0x0503, 0x0504, 0x0601, 0x0602, 0x0999};
uint32_t next_t = 0;
int16_t amp = 3000;

void command() {
  const uint32_t r = below(100);
  if (clean && r >= 60 && r < 72 && chance(80)) return;  // fewer stops, disarms, clears
  if (r < 45) {  // targets
    proto::Targets m;
    const uint32_t d = below(100);
    m.dt_us = d < 80 ? 10000 : d < 85 ? 5000 : d < 88 ? 20000 : d < 91 ? 1000 : d < 93 ? 0 : d < 95 ? 65535 : static_cast<uint16_t>(below(30000));
    m.points_count = static_cast<uint8_t>(chance(80) ? 13 : 1 + below(13));
    const uint32_t tw = below(100);
    if (tw < 75 && next_t) m.t0_us = next_t;
    else if (tw < 90) m.t0_us = now + below(400000);
    else m.t0_us = now - below(200000);
    for (uint8_t i = 0; i < m.points_count; ++i) {
      const int32_t base = static_cast<int32_t>(below(2 * amp + 1)) - amp;
      m.points[i].ulnar_radial = static_cast<int16_t>(base);
      m.points[i].flexion_extension = static_cast<int16_t>(chance(50) ? -base : static_cast<int32_t>(below(2 * amp + 1)) - amp);
      if (chance(1)) m.points[i].flexion_extension = static_cast<int16_t>(rnd());
    }
    next_t = m.t0_us + static_cast<uint32_t>(m.dt_us) * m.points_count;
    send(m);
  } else if (r < 52) {
    proto::StartTrajectory m;
    m.controller = static_cast<uint8_t>(chance(90) ? below(4) : below(8));
    send(m);
  } else if (r < 60) {
    send(proto::Arm());
  } else if (r < 64) {
    send(proto::Stop());
  } else if (r < 67) {
    send(proto::Disarm());
  } else if (r < 68) {
    if (!clean) send(proto::Estop());
  } else if (r < 72) {
    proto::ClearFault m;
    m.mask = static_cast<uint16_t>(chance(70) ? 0xFFFF : rnd());
    send(m);
  } else if (r < 82) {
    proto::SetParam m;
    m.param_id = kIds[below(sizeof kIds / sizeof kIds[0])];
    const uint32_t v = below(100);
    m.value = v < 40 ? static_cast<int32_t>(below(200) << 16) : v < 70 ? static_cast<int32_t>(below(1 << 20)) : v < 80 ? -static_cast<int32_t>(below(1 << 20)) : static_cast<int32_t>(rnd() * 2u);
    if (m.param_id == 0x0601) m.value = static_cast<int32_t>(1 + below(4));
    if (m.param_id == 0x0502 || m.param_id == 0x0501 || m.param_id == 0x0504) m.value = static_cast<int32_t>(50 + below(500));
    send(m);
  } else if (r < 84) {
    proto::ParamLoad m;
    m.source = static_cast<uint8_t>(below(3));
    send(m);
  } else if (r < 85) {
    send(proto::ParamSave());
  } else if (r < 87) {
    proto::Hello m;
    m.protocol_version = chance(90) ? proto::kProtocolVersion : 99;
    send(m);
  } else if (r < 89) {
    proto::Ping m;
    m.host_time_us = rnd();
    send(m);
  } else if (r < 90) {
    proto::GetParam m;
    m.param_id = kIds[below(sizeof kIds / sizeof kIds[0])];
    send(m);
  } else if (r < 91) {
    send(proto::GetCounters());
  } else if (r < 97) {  // the last frame again (a retry: a duplicate)
    if (last_len) feed(last_frame, last_len);
  } else {  // a payload of the wrong length for a command id
    uint8_t p[60];
    const uint8_t len = static_cast<uint8_t>(below(60));
    for (uint8_t i = 0; i < len; ++i) p[i] = static_cast<uint8_t>(rnd());
    const uint8_t ids[] = {0x04, 0x06, 0x09, 0x0A, 0x0E, 0x07, 0x0C};
    frame(ids[below(sizeof ids)], p, len);
  }
}

uint8_t sa[8192], sb[8192], ta[4096], tb[4096];

bool compare(long seed, long step, const char* what) {
  ++compared;
  const uint16_t na = old_tx(ta, sizeof ta), nb = new_tx(tb, sizeof tb);
  if (na != nb || memcmp(ta, tb, na) != 0) {
    fprintf(stderr, "seed %ld step %ld (%s): tx differs (%u vs %u bytes)\n", seed, step, what, na, nb);
    return false;
  }
  const size_t la = old_snap(sa), lb = new_snap(sb);
  if (la != lb || memcmp(sa, sb, la) != 0) {
    size_t i = 0;
    while (i < la && sa[i] == sb[i]) ++i;
    fprintf(stderr, "seed %ld step %ld (%s): state differs at byte %zu\n", seed, step, what, i);
    return false;
  }
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  const long seeds = argc > 1 ? atol(argv[1]) : 50;
  const long steps = argc > 2 ? atol(argv[2]) : 20000;
  for (long seed = 1; seed <= seeds; ++seed) {
    rs = 0x9E3779B97F4A7C15ull * static_cast<uint64_t>(seed) + 1;
    const uint8_t delay = static_cast<uint8_t>(seed % 3);
    clean = seed % 2 == 0;
    old_init(delay);
    new_init(delay);
    now = 1000u * (1 + below(1000));
    next_t = 0;
    amp = static_cast<int16_t>(500 + below(6000));
    const uint32_t cmd_pct = 2 + below(15);
    const uint32_t bg_pct = below(101);
    bool ok = compare(seed, 0, "init");
    for (long s = 1; s <= steps && ok; ++s) {
      if (chance(cmd_pct)) command();
      if (ok && chance(90)) {  // camera feedback
        proto::Feedback f;
        f.capture_us = now - below(3000);
        const int32_t fa = clean ? 40 : amp;
        f.ulnar_radial = static_cast<int16_t>(static_cast<int32_t>(below(2 * fa + 1)) - fa);
        f.flexion_extension = static_cast<int16_t>(static_cast<int32_t>(below(2 * fa + 1)) - fa);
        f.quality = static_cast<uint8_t>(chance(95) ? 255 : below(256));
        send(f);
      }
      ok = compare(seed, s, "rx");
      if (ok && chance(bg_pct)) {
        const bool pa = old_bg_pending(), pb = new_bg_pending();
        if (pa != pb) {
          fprintf(stderr, "seed %ld step %ld: background_pending differs\n", seed, s);
          ok = false;
          break;
        }
        if (pa) {
          old_bg();
          new_bg();
        }
        ok = compare(seed, s, "background");
      }
      if (!ok) break;
      now += chance(97) ? 1000u : 1000u * (2 + below(6));
      if (!clean && chance(1)) {
        old_overrun();
        new_overrun();
      }
      old_tick(now);
      new_tick(now);
      ok = compare(seed, s, "tick");
      if (sb[0] < 4) ++in_state[sb[0]];
    }
    if (!ok) ++mismatches;
  }
  printf("device_diff: %ld seeds, %ld frames, %ld comparisons, ticks idle/armed/running/fault %ld/%ld/%ld/%ld, %ld mismatching seeds\n",
         seeds, frames_sent, compared, in_state[0], in_state[1], in_state[2], in_state[3], mismatches);
  return mismatches ? 1 : 0;
}
