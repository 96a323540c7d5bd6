// Test harness for the C++ codec (firmware/core/frame.cpp, protocol_gen.h), driven by
// tests/test_protocol_*.py through stdin/stdout.
//
//   harness decode h2m|m2h|both   stdin: raw bytes. stdout: one line per accepted frame,
//                                 "F id seq crc name v1 v2 ..." (raw values, see
//                                 proto_dump_gen.h) or "F id seq crc DECODE_FAIL", then
//                                 "C frames_ok bad_cobs bad_length bad_crc overflow unknown_id".
//   harness count h2m|m2h|both    as decode, but prints only the C line (big streams).
//   harness encode                stdin: lines "id seq v1 v2 ...". stdout: frame hex or "ERR".
//   harness crc                   stdin: raw bytes. stdout: CRC-16 in hex.
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "frame.h"
#include "proto_dump_gen.h"

using wrist::FrameParser;
using wrist::proto::Accept;

static bool parse_accept(const char* s, Accept& a) {
  if (strcmp(s, "h2m") == 0) a = Accept::kHostToMcu;
  else if (strcmp(s, "m2h") == 0) a = Accept::kMcuToHost;
  else if (strcmp(s, "both") == 0) a = Accept::kBoth;
  else return false;
  return true;
}

static int run_decode(Accept accept, bool print_frames) {
  FrameParser parser(accept);
  static unsigned char chunk[1 << 16];
  size_t n;
  while ((n = fread(chunk, 1, sizeof chunk, stdin)) > 0) {
    for (size_t i = 0; i < n; ++i) {
      if (!parser.feed(chunk[i]) || !print_frames) continue;
      printf("F %u %u %u ", parser.id(), parser.seq(), parser.crc());
      if (!wrist::proto::dump(parser.id(), parser.payload(), parser.payload_len(), stdout)) printf("DECODE_FAIL");
      printf("\n");
    }
  }
  const wrist::FrameCounters& c = parser.counters();
  printf("C %lu %lu %lu %lu %lu %lu\n", static_cast<unsigned long>(c.frames_ok), static_cast<unsigned long>(c.bad_cobs),
         static_cast<unsigned long>(c.bad_length), static_cast<unsigned long>(c.bad_crc),
         static_cast<unsigned long>(c.overflow), static_cast<unsigned long>(c.unknown_id));
  return 0;
}

static int run_encode() {
  static char line[4096];
  while (fgets(line, sizeof line, stdin)) {
    long long v[256];
    int n = 0;
    char* p = line;
    char* end;
    for (;;) {
      long long x = strtoll(p, &end, 10);
      if (end == p || n == 256) break;
      v[n++] = x;
      p = end;
    }
    uint8_t payload[wrist::proto::kMaxPayload];
    uint8_t out[wrist::proto::kMaxWire];
    uint8_t len = n >= 2 ? wrist::proto::fill(static_cast<uint8_t>(v[0]), v + 2, n - 2, payload) : wrist::proto::kEncodeError;
    uint8_t w = len == wrist::proto::kEncodeError ? 0
                  : wrist::encode_frame(static_cast<uint8_t>(v[0]), static_cast<uint8_t>(v[1]), payload, len, out);
    if (w == 0) {
      printf("ERR\n");
      continue;
    }
    for (uint8_t i = 0; i < w; ++i) printf("%02x", out[i]);
    printf("\n");
  }
  return 0;
}

static int run_crc() {
  uint16_t crc = wrist::kCrcInit;
  int ch;
  while ((ch = getchar()) != EOF) crc = wrist::crc16_update(crc, static_cast<uint8_t>(ch));
  printf("%04x\n", crc);
  return 0;
}

int main(int argc, char** argv) {
  Accept accept = Accept::kBoth;
  if (argc == 3 && strcmp(argv[1], "decode") == 0 && parse_accept(argv[2], accept)) return run_decode(accept, true);
  if (argc == 3 && strcmp(argv[1], "count") == 0 && parse_accept(argv[2], accept)) return run_decode(accept, false);
  if (argc == 2 && strcmp(argv[1], "encode") == 0) return run_encode();
  if (argc == 2 && strcmp(argv[1], "crc") == 0) return run_crc();
  fprintf(stderr, "usage: harness decode|count h2m|m2h|both | encode | crc\n");
  return 2;
}
