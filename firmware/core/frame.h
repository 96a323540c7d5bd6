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
