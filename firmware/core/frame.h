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

// Writes one frame while its bytes are produced: the CRC and COBS run byte by byte, so the
// caller emits fields straight into the output (no payload buffer, no copy). A frame is one
// COBS block (kMaxRaw < 254): a zero byte only closes the current code. out must hold
// proto::kMaxWire bytes; at most proto::kMaxPayload payload bytes may be put.
// State: p_ the next output byte, start_ one past the open code byte, the CRC as two bytes.
class FrameWriter {
 public:
  __attribute__((always_inline)) FrameWriter(uint8_t* out, uint8_t id, uint8_t seq)
      : out_(out), start_(out + 1), p_(out + 1), hi_(0xFF), lo_(0xFF) {
    put(id);
    put(seq);
  }
  // 16 cycles a byte on the AVR (one inline asm block: the compiler's version took 30+). The
  // output pointer lives in X, which leaves Y to the caller for its field loads.
  __attribute__((always_inline)) void put(uint8_t b) {
#if defined(__AVR__)
    __asm__ volatile(
        "mov r30, %[hi]\n\t"  // crc = (crc << 8) ^ T[(crc >> 8) ^ b], as crc16_step
        "eor r30, %[b]\n\t"
        "ldi r31, hi8(%[t])\n\t"
        "lpm %[hi], Z\n\t"
        "eor %[hi], %[lo]\n\t"
        "inc r31\n\t"
        "lpm %[lo], Z\n\t"
        "st %a[p]+, %[b]\n\t"  // COBS: store b; a zero becomes the new code byte slot,
        "cpse %[b], __zero_reg__\n\t"
        "rjmp 1f\n\t"
        "movw r30, %A[s]\n\t"  // and the old code byte (start - 1) gets p - start
        "movw %A[s], %A[p]\n\t"
        "mov __tmp_reg__, %A[p]\n\t"
        "sub __tmp_reg__, r30\n\t"
        "st -Z, __tmp_reg__\n"
        "1:"
        : [hi] "+r"(hi_), [lo] "+r"(lo_), [p] "+x"(p_), [s] "+r"(start_)
        : [b] "r"(b), [t] "i"(&kCrcTables)
        : "r30", "r31", "memory");
#else
    const uint16_t crc = crc16_step(static_cast<uint16_t>(static_cast<uint16_t>(hi_ << 8) | lo_), b);
    hi_ = static_cast<uint8_t>(crc >> 8);
    lo_ = static_cast<uint8_t>(crc & 0xFFu);
    *p_++ = b;
    if (b == 0) {
      start_[-1] = static_cast<uint8_t>(p_ - start_);
      start_ = p_;
    }
#endif
  }
  __attribute__((always_inline)) void put_u16(uint16_t v) {  // little endian, as protocol_gen.h
    put(static_cast<uint8_t>(v & 0xFFu));
    put(static_cast<uint8_t>(v >> 8));
  }
  __attribute__((always_inline)) void put_u32(uint32_t v) {
    put_u16(static_cast<uint16_t>(v & 0xFFFFu));
    put_u16(static_cast<uint16_t>(v >> 16));
  }
  // The CRC (little endian), the last code byte and the delimiter; returns the frame's length.
  uint8_t finish() {
    const uint8_t lo = lo_, hi = hi_;
    raw(lo);
    raw(hi);
    start_[-1] = static_cast<uint8_t>(p_ - start_ + 1);
    *p_++ = 0;
    return static_cast<uint8_t>(p_ - out_);
  }

 private:
  void raw(uint8_t b) {  // COBS only (the CRC bytes themselves)
    *p_++ = b;
    if (b == 0) {
      start_[-1] = static_cast<uint8_t>(p_ - start_);
      start_ = p_;
    }
  }
  uint8_t* out_;
  uint8_t* start_;
  uint8_t* p_;
  uint8_t hi_, lo_;
};

// Writes one complete frame (COBS block and the 0x00 delimiter) to out, which must hold
// proto::kMaxWire bytes. Returns the number of bytes written, or 0 if len > kMaxPayload.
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

// Incremental decoder: feed() one byte at a time (e.g. from the UART receive ring).
// When feed() returns true, a checked frame is available through id(), seq(), payload(),
// payload_len() and crc() until the next call to feed().
class FrameParser {
 public:
  explicit FrameParser(proto::Accept accept);

  bool feed(uint8_t byte);

  uint8_t id() const { return buf_[0]; }
  uint8_t seq() const { return buf_[1]; }
  const uint8_t* payload() const { return buf_ + 2; }
  uint8_t payload_len() const { return payload_len_; }
  uint16_t crc() const { return crc_; }

  const FrameCounters& counters() const { return counters_; }
  void reset_counters();
  // Forget a partial frame (e.g. after a UART error); the bytes until the next delimiter are dropped.
  void resync();

 private:
  bool finish();
  void restart();

  uint8_t buf_[proto::kMaxWire];  // decoded bytes; at most kMaxRaw are ever used
  uint8_t dec_len_;
  uint8_t enc_len_;     // bytes of the current piece so far
  uint8_t remaining_;   // data bytes left in the current COBS block
  uint8_t code_;        // the current block's code byte
  bool skipping_;       // overflowed: drop bytes until the next delimiter
  uint8_t payload_len_;
  uint16_t crc_;
  proto::Accept accept_;
  FrameCounters counters_;
};

}  // namespace wrist

#endif  // WRIST_FRAME_H
