#include "frame.h"

#include "progmem.h"

namespace wrist {

static_assert(proto::kMaxRaw + 2 == proto::kMaxWire, "COBS adds one code byte, the delimiter one more");
static_assert(proto::kMaxRaw < 254, "one COBS block per frame");

namespace {

constexpr CrcTables make_crc_tables() {
  CrcTables t{};
  for (unsigned i = 0; i < 256; ++i) {
    unsigned c = i << 8;
    for (int k = 0; k < 8; ++k) c = (c & 0x8000u) ? ((c << 1) ^ 0x1021u) : (c << 1);
    t.hi[i] = static_cast<uint8_t>((c >> 8) & 0xFFu);
    t.lo[i] = static_cast<uint8_t>(c & 0xFFu);
  }
  return t;
}

}  // namespace

// 512 bytes of flash on the AVR; the alignment is what crc16_step's lookup relies on.
alignas(256) const CrcTables kCrcTables WRIST_PROGMEM = make_crc_tables();
static_assert(sizeof(CrcTables) == 512, "two 256-byte halves");

uint16_t crc16_update(uint16_t crc, uint8_t byte) { return crc16_step(crc, byte); }

uint16_t crc16(const uint8_t* data, uint8_t len, uint16_t crc) {
  for (uint8_t n = len; n != 0; --n) crc = crc16_step(crc, *data++);
  return crc;
}

uint8_t encode_frame(uint8_t id, uint8_t seq, const uint8_t* payload, uint8_t len, uint8_t* out) {
  if (len > proto::kMaxPayload) return 0;
  FrameWriter w(out, id, seq);
  for (uint8_t n = len; n != 0; --n) w.put(*payload++);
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
