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
#if defined(__AVR__)
  // crc16_step in a loop, 12.5 cycles a byte (avr-gcc's loop around crc16_step: 25): two bytes
  // a turn, the table's pages alternating as in Encoder::run (an odd count enters at B).
  if (len == 0) return crc;
  uint8_t hi = static_cast<uint8_t>(crc >> 8), lo = static_cast<uint8_t>(crc & 0xFFu), m;
  __asm__ volatile(
      "ldi r31, hi8(%[t])\n\t"
      "lsr %[n]\n\t"
      "brcc 1f\n\t"
      "inc %[n]\n\t"
      "mov %[m], %[lo]\n\t"
      "inc r31\n\t"
      "rjmp 3f\n"
      "1:\tld r30, %a[p]+\n\t"  // A: page hi, then lo; the low byte into m
      "eor r30, %[hi]\n\t"
      "lpm %[hi], Z\n\t"
      "eor %[hi], %[lo]\n\t"
      "inc r31\n\t"
      "lpm %[m], Z\n"
      "3:\tld r30, %a[p]+\n\t"  // B: page lo, then hi; the low byte into lo
      "eor r30, %[hi]\n\t"
      "lpm %[lo], Z\n\t"
      "dec r31\n\t"
      "lpm %[hi], Z\n\t"
      "eor %[hi], %[m]\n\t"
      "dec %[n]\n\t"
      "brne 1b"
      : [hi] "+r"(hi), [lo] "+r"(lo), [m] "=&r"(m), [p] "+e"(data), [n] "+r"(len)
      : [t] "i"(&kCrcTables)
      : "r30", "r31", "memory");
  return static_cast<uint16_t>(static_cast<uint16_t>(hi << 8) | lo);
#else
  for (uint8_t n = len; n != 0; --n) crc = crc16_step(crc, *data++);
  return crc;
#endif
}

namespace {

// The state of a frame being written: a frame is one COBS block (kMaxRaw < 254), so a zero
// byte only closes the current code.
struct Encoder {
  uint8_t* p;      // the next output byte
  uint8_t* start;  // one past the open code byte
  uint8_t hi, lo;  // the CRC register

  // n > 0 bytes from src: CRC and COBS.
  __attribute__((always_inline)) void run(const uint8_t* src, uint8_t n) {
#if defined(__AVR__)
    // Per byte (16.5 cycles, 27 for a zero; avr-gcc's loop: 35): store it; a zero (tested by
    // tst/breq, taken only for a zero) becomes the new code byte slot out of the loop, where the
    // old one (start - 1) gets p - start (Z is free then: the byte, r30, is 0); then the CRC
    // step with the byte in r30. The table's two pages alternate: byte A looks up hi then lo
    // (r31: page hi -> page lo), byte B lo then hi (back), so r31 is not reloaded a byte; the
    // low CRC byte is in lo after B and in m after A. Two bytes a turn; an odd count enters at B.
    uint8_t m;
    __asm__ volatile(
        "ldi r31, hi8(%[t])\n\t"
        "lsr %[n]\n\t"  // turns: n / 2, plus one entered at B when n is odd
        "brcc 1f\n\t"
        "inc %[n]\n\t"
        "mov %[m], %[lo]\n\t"
        "inc r31\n\t"
        "rjmp 3f\n"
        "1:\tld r30, %a[src]+\n\t"  // byte A (r31: page hi, low CRC byte in lo)
        "st %a[p]+, r30\n\t"
        "tst r30\n\t"
        "breq 5f\n"
        "2:\teor r30, %[hi]\n\t"
        "lpm %[hi], Z\n\t"
        "eor %[hi], %[lo]\n\t"
        "inc r31\n\t"
        "lpm %[m], Z\n"
        "3:\tld r30, %a[src]+\n\t"  // byte B (r31: page lo, low CRC byte in m)
        "st %a[p]+, r30\n\t"
        "tst r30\n\t"
        "breq 6f\n"
        "4:\teor r30, %[hi]\n\t"
        "lpm %[lo], Z\n\t"
        "dec r31\n\t"
        "lpm %[hi], Z\n\t"
        "eor %[hi], %[m]\n\t"
        "dec %[n]\n\t"
        "brne 1b\n\t"
        "rjmp 9f\n"
        "5:\tmovw r30, %A[s]\n\t"  // a zero at A: close the code, back with r30 = 0, r31 = page hi
        "movw %A[s], %A[p]\n\t"
        "mov __tmp_reg__, %A[p]\n\t"
        "sub __tmp_reg__, r30\n\t"
        "st -Z, __tmp_reg__\n\t"
        "clr r30\n\t"
        "ldi r31, hi8(%[t])\n\t"
        "rjmp 2b\n"
        "6:\tmovw r30, %A[s]\n\t"  // the same at B, r31 = page lo
        "movw %A[s], %A[p]\n\t"
        "mov __tmp_reg__, %A[p]\n\t"
        "sub __tmp_reg__, r30\n\t"
        "st -Z, __tmp_reg__\n\t"
        "clr r30\n\t"
        "ldi r31, hi8(%[t]+256)\n\t"
        "rjmp 4b\n"
        "9:\n"
        : [hi] "+r"(hi), [lo] "+r"(lo), [m] "=&r"(m), [p] "+x"(p), [s] "+r"(start), [src] "+e"(src), [n] "+r"(n)
        : [t] "i"(&kCrcTables)
        : "r30", "r31", "memory");
#else
    uint16_t crc = static_cast<uint16_t>(static_cast<uint16_t>(hi << 8) | lo);
    for (; n != 0; --n) {
      const uint8_t b = *src++;
      crc = crc16_step(crc, b);
      raw(b);
    }
    hi = static_cast<uint8_t>(crc >> 8);
    lo = static_cast<uint8_t>(crc & 0xFFu);
#endif
  }
  __attribute__((always_inline)) void put(uint8_t b) {
    const uint16_t crc = crc16_step(static_cast<uint16_t>(static_cast<uint16_t>(hi << 8) | lo), b);
    hi = static_cast<uint8_t>(crc >> 8);
    lo = static_cast<uint8_t>(crc & 0xFFu);
    raw(b);
  }
  __attribute__((always_inline)) void raw(uint8_t b) {  // COBS only
    *p++ = b;
    if (b == 0) {
      start[-1] = static_cast<uint8_t>(p - start);
      start = p;
    }
  }
};

}  // namespace

uint8_t encode_frame(uint8_t id, uint8_t seq, const uint8_t* payload, uint8_t len, uint8_t* out) {
  if (len > proto::kMaxPayload) return 0;
  Encoder e{out + 1, out + 1, 0xFF, 0xFF};
  e.put(id);  // (not a two-byte array for run(): it would take Y as a frame pointer)
  e.put(seq);
  if (len != 0) e.run(payload, len);
  const uint8_t lo = e.lo, hi = e.hi;  // the CRC, little endian
  e.raw(lo);
  e.raw(hi);
  e.start[-1] = static_cast<uint8_t>(e.p - e.start + 1);  // the last code byte
  *e.p++ = 0;                                             // the delimiter
  return static_cast<uint8_t>(e.p - out);
}

FrameParser::FrameParser(proto::Accept accept)
    : buf_(), len_(0), skipping_(false), payload_len_(0), crc_(0), accept_(accept), counters_() {}

void FrameParser::reset_counters() { counters_ = FrameCounters(); }

void FrameParser::restart() {
  len_ = 0;
  skipping_ = false;
}

void FrameParser::resync() {
  restart();
  skipping_ = true;
}

// The bytes of a piece are kept as they came (a copy loop, no per-byte state machine); COBS
// is undone once, at the delimiter (end_piece()).
bool FrameParser::feed(const uint8_t*& src, const uint8_t* end) {
  const uint8_t* p = src;
  bool got = false;
  while (p != end) {
    if (skipping_) {  // overflowed: drop the bytes up to the delimiter
      while (p != end && *p != 0) ++p;
      if (p == end) break;
    } else {
      const uint16_t avail = static_cast<uint16_t>(end - p);
      const uint8_t room = static_cast<uint8_t>(proto::kMaxWire - 1 - len_);
      const uint8_t n = avail < room ? static_cast<uint8_t>(avail) : room;
      const uint8_t k = frame_detail::copy_nonzero(buf_ + len_, p, n);
      p += k;
      len_ = static_cast<uint8_t>(len_ + k);
      if (p == end) break;
      if (*p != 0) {  // a kMaxWire-th byte before the delimiter
        ++counters_.overflow;
        skipping_ = true;
        continue;
      }
    }
    ++p;  // the delimiter
    if (end_piece()) {
      got = true;
      break;
    }
  }
  src = p;
  return got;
}

// COBS in place: each code byte after the first stands for a zero (a frame is shorter than a
// 0xFF block, so every block but the last ends in one); the decoded bytes start at buf_[1].
// False when a block runs past the end of the n bytes.
__attribute__((always_inline)) inline bool FrameParser::undo_cobs(uint8_t n) {
  uint8_t at = 0;
  uint8_t code = buf_[0];
  for (;;) {
    const uint8_t next = static_cast<uint8_t>(at + code);
    if (next >= n) return next == n;  // (next < at: wrapped past 255, also too far)
    if (next < at) return false;
    at = next;
    code = buf_[at];
    buf_[at] = 0;
  }
}

bool FrameParser::end_piece() {
  if (skipping_ || len_ == 0) {  // end of an overflow (already counted), or an empty piece
    restart();
    return false;
  }
  const uint8_t n = len_;
  restart();
  if (!undo_cobs(n)) {
    ++counters_.bad_cobs;
    return false;
  }
  const uint8_t dec = static_cast<uint8_t>(n - 1);  // decoded bytes, at buf_ + 1
  if (dec < 4) {
    ++counters_.bad_length;
    return false;
  }
  const uint8_t* d = buf_ + 1;
  const uint8_t body = static_cast<uint8_t>(dec - 2);
  const uint16_t got = static_cast<uint16_t>(d[body] | static_cast<uint16_t>(d[body + 1] << 8));
  const uint16_t want = crc16(d, body);
  if (got != want) {
    ++counters_.bad_crc;
    return false;
  }
  const uint8_t plen = static_cast<uint8_t>(body - 2);
  // The FEEDBACK frame (1 kHz) as check_payload takes it, without its chain of id compares.
  static_assert(proto::Feedback::kMinSize == proto::Feedback::kMaxSize, "fixed-size feedback");
  const bool feedback_ok =
      d[0] == proto::Feedback::kId && plen == proto::Feedback::kMinSize && accept_ != proto::Accept::kMcuToHost;
  if (!feedback_ok) {
    const proto::Check c = proto::check_payload(d[0], plen, accept_);
    if (c == proto::Check::kUnknownId) {
      ++counters_.unknown_id;
      return false;
    }
    if (c == proto::Check::kBadLength) {
      ++counters_.bad_length;
      return false;
    }
  }
  payload_len_ = plen;
  crc_ = got;
  ++counters_.frames_ok;
  return true;
}

}  // namespace wrist
