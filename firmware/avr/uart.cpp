// USART0 at 1,000,000 baud: U2X, UBRR = 1 (16 MHz / (8 * 2) = 1 MHz exactly, 0 % error),
// 8N1, interrupt-driven rings: RX 128 bytes (holds more than a control tick's worth at full
// rate: 100 bytes/ms), TX 64 bytes (the device keeps its own 256-byte TX ring behind it).
#include <avr/interrupt.h>
#include <avr/io.h>

#include "board.h"

namespace {
constexpr uint8_t kRxSize = 128;  // powers of two
constexpr uint8_t kTxSize = 64;
constexpr uint8_t kRxMask = kRxSize - 1;
constexpr uint8_t kTxMask = kTxSize - 1;
uint8_t rx_buf[kRxSize];
uint8_t tx_buf[kTxSize];
volatile uint8_t rx_head, rx_tail;  // ISR writes head, main reads tail
volatile uint8_t tx_head, tx_tail;  // main writes head, ISR reads tail
volatile uint16_t rx_overflow, rx_errors, tx_dropped;
volatile uint16_t rx_lost;  // overflow + USART data overruns, not yet reported
}  // namespace

static_assert(board::kCpuHz / (8UL * board::kBaud) - 1 == 1, "UBRR0 = 1 at 16 MHz, U2X");

ISR(USART0_RX_vect) {
  const uint8_t status = UCSR0A;
  const uint8_t c = UDR0;
  if (status & (_BV(FE0) | _BV(DOR0))) ++rx_errors;
  if (status & _BV(DOR0)) ++rx_lost;
  const uint8_t h = rx_head;
  const uint8_t n = static_cast<uint8_t>((h + 1u) & kRxMask);
  if (n == rx_tail) {
    ++rx_overflow;
    ++rx_lost;
    return;
  }
  rx_buf[h] = c;
  rx_head = n;
}

ISR(USART0_UDRE_vect) {
  const uint8_t t = tx_tail;
  if (t == tx_head) {
    UCSR0B &= static_cast<uint8_t>(~_BV(UDRIE0));
    return;
  }
  UDR0 = tx_buf[t];
  tx_tail = static_cast<uint8_t>((t + 1u) & kTxMask);
}

namespace board {

void uart_init() {
  UBRR0H = 0;
  UBRR0L = static_cast<uint8_t>(kCpuHz / (8UL * kBaud) - 1);
  UCSR0A = _BV(U2X0);
  UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);  // 8N1
  UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

bool uart_read(uint8_t* byte) {
  const uint8_t t = rx_tail;
  if (t == rx_head) return false;
  *byte = rx_buf[t];
  rx_tail = static_cast<uint8_t>((t + 1u) & kRxMask);
  return true;
}

bool uart_rx_pending() { return rx_tail != rx_head; }

const uint8_t* uart_rx_span(uint8_t* n) {
  const uint8_t t = rx_tail;
  const uint8_t h = rx_head;
  *n = static_cast<uint8_t>(h >= t ? h - t : kRxSize - t);  // up to the head, or the ring's end
  return &rx_buf[t];
}

void uart_rx_consume(uint8_t n) { rx_tail = static_cast<uint8_t>((rx_tail + n) & kRxMask); }

bool uart_write(uint8_t byte) {
  const uint8_t h = tx_head;
  const uint8_t n = static_cast<uint8_t>((h + 1u) & kTxMask);
  if (n == tx_tail) {
    ++tx_dropped;
    return false;
  }
  tx_buf[h] = byte;
  tx_head = n;
  // Not atomic, and benign: the UDRE interrupt only ever clears UDRIE0, which is set here.
  UCSR0B |= _BV(UDRIE0);
  return true;
}

uint8_t uart_tx_free() { return static_cast<uint8_t>((tx_tail - tx_head - 1u) & kTxMask); }

uint8_t* uart_tx_span(uint8_t* n) {
  const uint8_t h = tx_head;
  const uint8_t free_bytes = static_cast<uint8_t>((tx_tail - h - 1u) & kTxMask);
  const uint8_t to_end = static_cast<uint8_t>(kTxSize - h);
  *n = free_bytes < to_end ? free_bytes : to_end;
  return &tx_buf[h];
}

void uart_tx_commit(uint8_t n) {
  if (n == 0) return;
  tx_head = static_cast<uint8_t>((tx_head + n) & kTxMask);
  UCSR0B |= _BV(UDRIE0);  // as in uart_write
}

uint8_t uart_write_buf(const uint8_t* p, uint8_t n) {
  uint8_t i = 0;
  while (i < n && uart_write(p[i])) ++i;
  return i;
}

uint16_t uart_take_rx_lost() {
  if (!rx_lost) return 0;
  const uint8_t s = SREG;
  cli();
  const uint16_t n = rx_lost;
  rx_lost = 0;
  SREG = s;
  return n;
}

UartCounters uart_counters() {
  const uint8_t s = SREG;
  cli();
  const UartCounters c{rx_overflow, rx_errors, tx_dropped};
  SREG = s;
  return c;
}

}  // namespace board
