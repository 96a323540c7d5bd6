#include "frame.h"

namespace wrist {

static_assert(proto::kMaxRaw + 2 == proto::kMaxWire, "COBS adds one code byte, the delimiter one more");
static_assert(proto::kMaxRaw < 254, "one COBS block per frame");

uint16_t crc16_update(uint16_t crc, uint8_t byte) {
  // Table-free byte step of the 0x1021 polynomial (no 32-bit or 64-bit arithmetic on the AVR).
  uint8_t x = static_cast<uint8_t>(static_cast<uint8_t>(crc >> 8) ^ byte);
  x = static_cast<uint8_t>(x ^ (x >> 4));
  const uint16_t x16 = x;
  return static_cast<uint16_t>(static_cast<uint16_t>(crc << 8) ^ static_cast<uint16_t>(x16 << 12) ^
                               static_cast<uint16_t>(x16 << 5) ^ x16);
}

uint16_t crc16(const uint8_t* data, uint8_t len, uint16_t crc) {
  for (uint8_t i = 0; i < len; ++i) crc = crc16_update(crc, data[i]);
  return crc;
}

namespace {

// COBS encoder writing straight into the output; the code byte of each block is patched
// when the block ends.
struct CobsWriter {
  uint8_t* out;
  uint8_t pos;
  uint8_t code_pos;
  uint8_t code;

  explicit CobsWriter(uint8_t* o) : out(o), pos(1), code_pos(0), code(1) {}

  void put(uint8_t b) {
    if (b == 0) {
      close_block();
      return;
    }
    out[pos++] = b;
    if (++code == 0xFF) close_block();
  }
  void close_block() {
    out[code_pos] = code;
    code_pos = pos++;
    code = 1;
  }
  uint8_t finish() {
    out[code_pos] = code;
    out[pos++] = 0;
    return pos;
  }
};

}  // namespace

uint8_t encode_frame(uint8_t id, uint8_t seq, const uint8_t* payload, uint8_t len, uint8_t* out) {
  if (len > proto::kMaxPayload) return 0;
  CobsWriter w(out);
  uint16_t crc = crc16_update(crc16_update(kCrcInit, id), seq);
  w.put(id);
  w.put(seq);
  for (uint8_t i = 0; i < len; ++i) {
    crc = crc16_update(crc, payload[i]);
    w.put(payload[i]);
  }
  w.put(static_cast<uint8_t>(crc & 0xFFu));
  w.put(static_cast<uint8_t>(crc >> 8));
  return w.finish();
}

FrameParser::FrameParser(proto::Accept accept)
    : buf_(), dec_len_(0), enc_len_(0), remaining_(0), code_(0), skipping_(false), payload_len_(0), crc_(0),
      accept_(accept), counters_() {}

void FrameParser::reset_counters() { counters_ = FrameCounters(); }

void FrameParser::restart() {
  dec_len_ = 0;
  enc_len_ = 0;
  remaining_ = 0;
  skipping_ = false;
}

void FrameParser::resync() {
  restart();
  skipping_ = true;
}

bool FrameParser::feed(uint8_t byte) {
  if (byte == 0) return finish();
  if (skipping_) return false;
  if (enc_len_ == proto::kMaxWire - 1) {
    ++counters_.overflow;
    skipping_ = true;
    return false;
  }
  ++enc_len_;
  if (remaining_ == 0) {
    // A code byte; the previous block (if any, and if shorter than 254) ended in a zero.
    if (enc_len_ > 1 && code_ != 0xFF) buf_[dec_len_++] = 0;
    code_ = byte;
    remaining_ = static_cast<uint8_t>(byte - 1);
  } else {
    buf_[dec_len_++] = byte;
    --remaining_;
  }
  return false;
}

bool FrameParser::finish() {
  if (skipping_ || enc_len_ == 0) {  // end of an overflow (already counted), or an empty piece
    restart();
    return false;
  }
  const bool cobs_ok = remaining_ == 0;
  const uint8_t n = dec_len_;
  restart();
  if (!cobs_ok) {
    ++counters_.bad_cobs;
    return false;
  }
  if (n < 4) {
    ++counters_.bad_length;
    return false;
  }
  const uint8_t body = static_cast<uint8_t>(n - 2);
  const uint16_t got = static_cast<uint16_t>(buf_[body] | static_cast<uint16_t>(buf_[body + 1] << 8));
  const uint16_t want = crc16(buf_, body);
  if (got != want) {
    ++counters_.bad_crc;
    return false;
  }
  const uint8_t plen = static_cast<uint8_t>(body - 2);
  switch (proto::check_payload(buf_[0], plen, accept_)) {
    case proto::Check::kUnknownId:
      ++counters_.unknown_id;
      return false;
    case proto::Check::kBadLength:
      ++counters_.bad_length;
      return false;
    case proto::Check::kOk:
      break;
  }
  payload_len_ = plen;
  crc_ = got;
  ++counters_.frames_ok;
  return true;
}

}  // namespace wrist
