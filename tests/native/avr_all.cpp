// Compile check: every generated encode/decode and the frame API, for avr-g++ and g++ with
// the project's warning flags (tests/test_protocol_native.py). Not linked into anything.
#include "frame.h"
#include "proto_dump_gen.h"

uint8_t check_all(uint8_t id, const uint8_t* p, uint8_t len, uint8_t* out, FILE* f) {
  long long v[4] = {1, 2, 3, 4};
  const wrist::proto::Telemetry t = wrist::proto::Telemetry();
  uint8_t n = wrist::encode_message(t, 1, out);
  n = static_cast<uint8_t>(n + wrist::proto::fill(id, v, 4, out));
  return static_cast<uint8_t>(n + (wrist::proto::dump(id, p, len, f) ? 1 : 0));
}
