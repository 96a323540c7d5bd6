// USART0 at 1,000,000 baud: U2X, UBRR = 1 (16 MHz / (8 * 2) = 1 MHz exactly, 0 % error),
// 8N1, interrupt-driven: RX into a 256-byte ring (16 camera frames: it holds what arrives while
// the loop is behind, the ticks of a fast move back to back, rather than dropping it); TX straight
// from the device's 256-byte ring (uart_tx_attach), no copy.
#include <avr/interrupt.h>
#include <avr/io.h>

#include "board.h"

namespace {
constexpr uint16_t kRxSize = 256;  // 8-bit indices wrap by themselves (no mask)
struct Uart {
  const uint8_t* tx_ring;             // the device's TX ring (256 bytes)
  volatile uint8_t rx_head, rx_tail;  // ISR writes head, main reads tail
  volatile uint8_t tx_tail, tx_end;   // ring indices: ISR writes tail, main writes end
  volatile uint16_t rx_overflow, rx_errors, tx_dropped;
  volatile uint16_t rx_lost;  // overflow + USART data overruns, not yet reported
};
Uart g_uart;
// The ring is 256-byte aligned: the RX interrupt's assembly forms a slot's address as
// (hi8(ring), index), with no 16-bit addition. It is in the plain .bss section, which the
// linker script places before every .bss.* section of -fdata-sections: the ring starts .bss
// (no alignment padding) in any link order, the Makefile's or PlatformIO's.
alignas(256) uint8_t rx_buf[kRxSize] __attribute__((section(".bss")));
volatile uint8_t &rx_head = g_uart.rx_head, &rx_tail = g_uart.rx_tail;
volatile uint16_t &rx_overflow = g_uart.rx_overflow, &rx_errors = g_uart.rx_errors, &tx_dropped = g_uart.tx_dropped;
volatile uint16_t& rx_lost = g_uart.rx_lost;
}  // namespace

static_assert(board::kCpuHz / (8UL * board::kBaud) - 1 == 1, "UBRR0 = 1 at 16 MHz, U2X");

// The two interrupts in assembly (ISR_NAKED), a received / sent byte each (~25 in and ~60
// out per ms), so every cycle here counts about 85 times a millisecond. They do not re-enable
// interrupts: they are shorter than a step interrupt's own latency budget.
//
// RX (48 cycles with entry and reti; avr-gcc: 84): r24, r30, r31 and SREG saved. The byte is
// stored at the head slot before the full check: that slot is never part of the waiting data
// (tail..head-1), so a byte refused on overflow overwrites nothing. Same as the C it replaces:
//   status = UCSR0A; c = UDR0;
//   if (status & (FE0 | DOR0)) ++rx_errors;   if (status & DOR0) ++rx_lost;   (slow path)
//   n = head + 1 (8 bits); if (n == tail) { ++rx_overflow; ++rx_lost; } else { buf[head] = c; head = n; }
ISR(USART0_RX_vect, ISR_NAKED) {
  __asm__ volatile(
      "push r30\n\t"
      "in   r30, __SREG__\n\t"
      "push r30\n\t"
      "push r31\n\t"
      "push r24\n\t"
      "lds  r24, %[ucsra]\n\t"  // status before data
      "andi r24, %[err]\n\t"
      "brne 3f\n"
      "1:\tlds  r30, %[head]\n\t"
      "ldi  r31, hi8(%[buf])\n\t"  // Z = &rx[head]
      "lds  r24, %[udr]\n\t"
      "st   Z, r24\n\t"
      "inc  r30\n\t"
      "lds  r24, %[tail]\n\t"
      "cp   r30, r24\n\t"
      "breq 4f\n\t"
      "sts  %[head], r30\n"
      "2:\tpop  r24\n\t"
      "pop  r31\n\t"
      "pop  r30\n\t"
      "out  __SREG__, r30\n\t"
      "pop  r30\n\t"
      "reti\n"
      "3:\tlds  r30, %[errors]\n\t"  // frame error or data overrun (r24: the flags)
      "lds  r31, %[errors]+1\n\t"
      "adiw r30, 1\n\t"
      "sts  %[errors]+1, r31\n\t"
      "sts  %[errors], r30\n\t"
      "sbrs r24, %[dor]\n\t"
      "rjmp 1b\n\t"
      "lds  r30, %[lost]\n\t"
      "lds  r31, %[lost]+1\n\t"
      "adiw r30, 1\n\t"
      "sts  %[lost]+1, r31\n\t"
      "sts  %[lost], r30\n\t"
      "rjmp 1b\n"
      "4:\tlds  r30, %[overflow]\n\t"  // ring full: the byte is dropped
      "lds  r31, %[overflow]+1\n\t"
      "adiw r30, 1\n\t"
      "sts  %[overflow]+1, r31\n\t"
      "sts  %[overflow], r30\n\t"
      "lds  r30, %[lost]\n\t"
      "lds  r31, %[lost]+1\n\t"
      "adiw r30, 1\n\t"
      "sts  %[lost]+1, r31\n\t"
      "sts  %[lost], r30\n\t"
      "rjmp 2b\n"
      :
      : [ucsra] "n"(_SFR_MEM_ADDR(UCSR0A)), [udr] "n"(_SFR_MEM_ADDR(UDR0)),
        [err] "n"(_BV(FE0) | _BV(DOR0)), [dor] "n"(DOR0), [buf] "i"(rx_buf), [head] "i"(&g_uart.rx_head),
        [tail] "i"(&g_uart.rx_tail), [errors] "i"(&g_uart.rx_errors), [lost] "i"(&g_uart.rx_lost),
        [overflow] "i"(&g_uart.rx_overflow));
}

// UDRE (48 cycles with entry and reti, 40 when empty): r30, r31 and SREG saved. The byte comes
// straight from the device's ring (tx_ring, any address: + tail with the carry). Same as
//   t = tail; if (t == end) UCSR0B &= ~UDRIE0; else { UDR0 = tx_ring[t]; tail = t + 1; }  (8-bit indices)
ISR(USART0_UDRE_vect, ISR_NAKED) {
  __asm__ volatile(
      "push r30\n\t"
      "in   r30, __SREG__\n\t"
      "push r30\n\t"
      "push r31\n\t"
      "lds  r30, %[tail]\n\t"
      "lds  r31, %[end]\n\t"
      "cp   r30, r31\n\t"
      "breq 3f\n\t"
      "lds  r31, %[ring]\n\t"  // Z = tx_ring + tail
      "add  r30, r31\n\t"
      "lds  r31, %[ring]+1\n\t"
      "brcc 1f\n\t"
      "inc  r31\n"
      "1:\tld   r31, Z\n\t"
      "sts  %[udr], r31\n\t"
      "lds  r30, %[tail]\n\t"
      "inc  r30\n\t"
      "sts  %[tail], r30\n"
      "2:\tpop  r31\n\t"
      "pop  r30\n\t"
      "out  __SREG__, r30\n\t"
      "pop  r30\n\t"
      "reti\n"
      "3:\tlds  r31, %[ucsrb]\n\t"  // nothing ready: no more UDRE interrupts until uart_tx_publish
      "andi r31, %[noudrie]\n\t"
      "sts  %[ucsrb], r31\n\t"
      "rjmp 2b\n"
      :
      : [ucsrb] "n"(_SFR_MEM_ADDR(UCSR0B)), [udr] "n"(_SFR_MEM_ADDR(UDR0)),
        [noudrie] "n"(static_cast<uint8_t>(~_BV(UDRIE0))), [ring] "i"(&g_uart.tx_ring), [tail] "i"(&g_uart.tx_tail),
        [end] "i"(&g_uart.tx_end));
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
  rx_tail = static_cast<uint8_t>(t + 1u);
  return true;
}

bool uart_rx_pending() { return rx_tail != rx_head; }

const uint8_t* uart_rx_span(uint8_t* n) {
  const uint8_t t = rx_tail;
  const uint8_t h = rx_head;
  *n = static_cast<uint8_t>(h >= t ? h - t : kRxSize - t);  // up to the head, or the ring's end
  return &rx_buf[t];
}

void uart_rx_consume(uint8_t n) { rx_tail = static_cast<uint8_t>(rx_tail + n); }

void uart_tx_attach(const uint8_t* ring) {
  UCSR0B &= static_cast<uint8_t>(~_BV(UDRIE0));
  g_uart.tx_ring = ring;
  g_uart.tx_tail = 0;
  g_uart.tx_end = 0;
}

uint8_t uart_tx_tail() { return g_uart.tx_tail; }

void uart_tx_publish(uint8_t end) {
  if (end == g_uart.tx_end) return;
  g_uart.tx_end = end;  // (one byte: the interrupt sees the old end or the new)
  // Not atomic, and benign: the UDRE interrupt only ever clears UDRIE0, which is set here.
  UCSR0B |= _BV(UDRIE0);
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
