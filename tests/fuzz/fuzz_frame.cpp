// libFuzzer target for the firmware frame parser (firmware/core/frame.cpp).
//   clang++ -std=c++14 -g -O1 -fsanitize=fuzzer,address,undefined -I firmware/core -I tests/native \
//       tests/fuzz/fuzz_frame.cpp firmware/core/frame.cpp -o fuzz_frame
//   ./fuzz_frame -max_total_time=20 NEW_UNITS_DIR tests/fuzz/corpus
// Besides memory safety it traps on a broken invariant:
//  - every non-empty piece between delimiters ends as exactly one counter (ok or an error);
//  - an accepted payload decodes and re-encodes to the same bytes;
//  - re-framing an accepted frame gives a frame the parser accepts again, unchanged.
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "frame.h"
#include "proto_dump_gen.h"

using wrist::FrameCounters;
using wrist::FrameParser;
using wrist::proto::Accept;

static uint32_t total(const FrameCounters& c) {
  return c.frames_ok + c.bad_cobs + c.bad_length + c.bad_crc + c.overflow + c.unknown_id;
}

static void check_accepted(const FrameParser& p) {
  uint8_t again[wrist::proto::kMaxPayload];
  const uint8_t n = wrist::proto::reencode(p.id(), p.payload(), p.payload_len(), again);
  if (n != p.payload_len() || memcmp(again, p.payload(), n) != 0) __builtin_trap();
  uint8_t wire[wrist::proto::kMaxWire];
  const uint8_t w = wrist::encode_frame(p.id(), p.seq(), p.payload(), p.payload_len(), wire);
  if (w == 0 || w > wrist::proto::kMaxWire || wire[w - 1] != 0) __builtin_trap();
  FrameParser q(Accept::kBoth);
  bool got = false;
  for (uint8_t i = 0; i < w; ++i) {
    const bool done = q.feed(wire[i]);
    if (done && (i != w - 1 || got)) __builtin_trap();
    got = got || done;
  }
  if (!got || q.id() != p.id() || q.seq() != p.seq() || q.crc() != p.crc() || q.payload_len() != p.payload_len() ||
      memcmp(q.payload(), p.payload(), p.payload_len()) != 0)
    __builtin_trap();
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const Accept kModes[] = {Accept::kHostToMcu, Accept::kMcuToHost, Accept::kBoth};
  for (Accept mode : kModes) {
    FrameParser parser(mode);
    uint32_t pieces = 0;    // non-empty pieces that ended (by a delimiter or by overflowing)
    size_t run = 0;         // bytes of the current piece
    bool overflowed = false;
    for (size_t i = 0; i < size; ++i) {
      const uint8_t b = data[i];
      if (b == 0) {
        if (run > 0 && !overflowed) ++pieces;
        run = 0;
        overflowed = false;
      } else if (!overflowed && ++run == wrist::proto::kMaxWire) {
        ++pieces;
        overflowed = true;
      }
      if (parser.feed(b)) check_accepted(parser);
    }
    if (total(parser.counters()) != pieces) __builtin_trap();
  }
  return 0;
}
