// Framing of the wristctl serial protocol (spec: protocol/README.md).
//
// A frame on the wire is COBS(id, seq, payload, crc16_le) followed by one 0x00 delimiter,
// at most proto::kMaxWire (64) bytes. CRC is CRC-16/IBM-3740 (CCITT-FALSE) over id, seq
// and payload. Portable C++14: no heap, no STL, no exceptions, no floating point.
#ifndef WRIST_FRAME_H
#define WRIST_FRAME_H

#include <stdint.h>

#include "protocol_gen.h"

namespace wrist {

// CRC-16/IBM-3740: poly 0x1021, init 0xFFFF, no reflection, xorout 0; check("123456789") = 0x29B1.
constexpr uint16_t kCrcInit = 0xFFFFu;
uint16_t crc16_update(uint16_t crc, uint8_t byte);
uint16_t crc16(const uint8_t* data, uint8_t len, uint16_t crc = kCrcInit);

// The byte table T[i] (the CRC register after shifting byte i through a zero register), split
// into its high and low bytes. In flash on the AVR, 256-byte aligned: hi[i] is at the address
// (hi8(table), i), so a lookup needs no addition (frame.cpp).
struct CrcTables {
  uint8_t hi[256];
  uint8_t lo[256];
};
extern const CrcTables kCrcTables;

// One byte: crc = (crc << 8) ^ T[(crc >> 8) ^ b]; 11 cycles on the AVR.
__attribute__((always_inline)) inline uint16_t crc16_step(uint16_t crc, uint8_t b) {
  const uint8_t i = static_cast<uint8_t>(static_cast<uint8_t>(crc >> 8) ^ b);
  uint8_t hi, lo;
#if defined(__AVR__)
  // Z = (hi8(table), i), then Z + 256: the same as hi[i], lo[i] below, without the 16-bit
  // address arithmetic avr-gcc would emit (it cannot know the alignment).
  uint16_t z;
  __asm__("mov %A2, %3\n\t"
          "ldi %B2, hi8(%4)\n\t"
          "lpm %0, Z\n\t"
          "inc %B2\n\t"
          "lpm %1, Z"
          : "=r"(hi), "=r"(lo), "=&z"(z)
          : "r"(i), "i"(&kCrcTables));
#else
  hi = kCrcTables.hi[i];
  lo = kCrcTables.lo[i];
#endif
  return static_cast<uint16_t>(static_cast<uint16_t>(static_cast<uint8_t>(hi ^ static_cast<uint8_t>(crc)) << 8) | lo);
}

namespace frame_detail {
// Copies up to n bytes from src to dst, stopping before a zero; returns the count copied.
__attribute__((always_inline)) inline uint8_t copy_nonzero(uint8_t* dst, const uint8_t* src, uint8_t n) {
#if defined(__AVR__)
  // 9 cycles a byte (avr-gcc's loop: 11)
  if (n == 0) return 0;
  uint8_t left = n, b;
  __asm__ volatile(
      "1:\tld %[b], %a[src]+\n\t"
      "tst %[b]\n\t"
      "breq 2f\n\t"
      "st %a[dst]+, %[b]\n\t"
      "dec %[left]\n\t"
      "brne 1b\n"
      "2:\n"
      : [b] "=&r"(b), [left] "+r"(left), [src] "+e"(src), [dst] "+e"(dst)
      :
      : "memory");
  return static_cast<uint8_t>(n - left);
#else
  uint8_t k = 0;
  for (; k != n; ++k) {
    const uint8_t b = *src++;
    if (b == 0) break;
    *dst++ = b;
  }
  return k;
#endif
}
}  // namespace frame_detail

// Writes one complete frame (COBS block and the 0x00 delimiter) to out, which must hold
// proto::kMaxWire bytes. Returns the number of bytes written, or 0 if len > kMaxPayload.
// CRC and COBS in one pass straight into out: about 20 cycles a byte on the AVR.
uint8_t encode_frame(uint8_t id, uint8_t seq, const uint8_t* payload, uint8_t len, uint8_t* out);

// Encodes a generated message struct (protocol_gen.h) as a frame; 0 on an invalid message.
template <class M>
uint8_t encode_message(const M& msg, uint8_t seq, uint8_t* out) {
  uint8_t payload[proto::kMaxPayload];
  const uint8_t len = encode(msg, payload);
  if (len == proto::kEncodeError) return 0;
  return encode_frame(M::kId, seq, payload, len, out);
}

// Every non-empty piece of input between two 0x00 bytes ends as exactly one of these.
struct FrameCounters {
  uint32_t frames_ok;
  uint32_t bad_cobs;    // COBS block runs past the delimiter
  uint32_t bad_length;  // shorter than id+seq+crc, or payload size wrong for the id
  uint32_t bad_crc;
  uint32_t overflow;    // more than kMaxWire - 1 bytes without a delimiter
  uint32_t unknown_id;  // id not in the table, or not one this receiver accepts
};

// Incremental decoder: feed() bytes as they come (e.g. from the UART receive ring).
// When feed() returns true, a checked frame is available through id(), seq(), payload(),
// payload_len() and crc() until the next call to feed().
class FrameParser {
 public:
  explicit FrameParser(proto::Accept accept);

  // Consumes bytes from p up to end, stopping right after a byte that completes a checked
  // frame (true; p then points after it). false: all consumed, no frame. About 9 cycles a
  // byte on the AVR, plus the check of each frame at its delimiter.
  bool feed(const uint8_t*& p, const uint8_t* end);
  bool feed(uint8_t byte) {
    const uint8_t* p = &byte;
    return feed(p, p + 1);
  }

  // The first step of feed(), alone: when no piece overflowed, copies the bytes before the
  // first zero of p[0..n) into the piece (as many as fit) and returns their count; 0 when
  // skipping. feed() from p + the count then goes on as feed() from p would have. For the
  // caller's common case, a chunk inside a frame, without feed()'s prologue.
  __attribute__((always_inline)) uint8_t take(const uint8_t* p, uint8_t n) {
    if (skipping_) return 0;
    const uint8_t room = static_cast<uint8_t>(proto::kMaxWire - 1 - len_);
    const uint8_t k = frame_detail::copy_nonzero(buf_ + len_, p, n < room ? n : room);
    len_ = static_cast<uint8_t>(len_ + k);
    return k;
  }

  // What feed() does at a 0x00 byte: ends the piece; true when it was a checked frame.
  bool end_piece();

  uint8_t id() const { return buf_[1]; }
  uint8_t seq() const { return buf_[2]; }
  const uint8_t* payload() const { return buf_ + 3; }
  uint8_t payload_len() const { return payload_len_; }
  uint16_t crc() const { return crc_; }

  const FrameCounters& counters() const { return counters_; }
  void reset_counters();
  // Forget a partial frame (e.g. after a UART error); the bytes until the next delimiter are dropped.
  void resync();

 private:
  bool undo_cobs(uint8_t n);
  void restart();

  uint8_t buf_[proto::kMaxWire];  // the piece as received (COBS); decoded in place from buf_[1]
  uint8_t len_;         // bytes of the current piece so far
  bool skipping_;       // overflowed: drop bytes until the next delimiter
  uint8_t payload_len_;
  uint16_t crc_;
  proto::Accept accept_;
  FrameCounters counters_;
};

}  // namespace wrist

#endif  // WRIST_FRAME_H
