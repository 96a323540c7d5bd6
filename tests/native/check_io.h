// What the AVR-vs-host check programs share (tests/avr_check.py builds each twice: g++ on the
// host, avr-g++ for the ATmega2560 run in simavr): their output (USART0 on the AVR, stdout on the
// host), the end of a run, a cycle clock, and their two random generators. Each program keeps
// its own checksum mixer: its pinned checksums depend on it.
#pragma once
#include <stdint.h>

#ifdef __AVR__
#include <avr/io.h>
inline void check_put(uint8_t c) {
    while (!(UCSR0A & _BV(UDRE0))) {
    }
    UDR0 = c;
}
inline void check_begin() { UCSR0B = _BV(TXEN0); }
// Stops simavr: sleeping with interrupts off ends the simulation.
inline void check_end() { __asm__ volatile("cli\n\tsleep"); }
// Timer1 at clk/1 where the program starts it; 0 on the host.
inline uint16_t check_now() { return TCNT1; }
#else
#include <stdio.h>
inline void check_put(uint8_t c) { putchar(c); }
inline void check_begin() {}
inline void check_end() {}
inline uint16_t check_now() { return 0; }
#endif

inline void check_puts(const char* s) {
    while (*s) check_put(static_cast<uint8_t>(*s++));
}

// v in 8 hex digits (the tests read them).
inline void check_hex32(uint32_t v) {
    const char* hex = "0123456789abcdef";
    for (int i = 7; i >= 0; --i) check_put(static_cast<uint8_t>(hex[(v >> (4 * i)) & 15u]));
}
inline void check_hex32_line(uint32_t v) {
    check_hex32(v);
    check_put('\n');
}

// Numerical Recipes' LCG.
struct CheckLcg {
    uint32_t s;
    uint32_t next() {
        s = s * 1664525u + 1013904223u;
        return s;
    }
};

// Marsaglia's xorshift32.
struct CheckXorshift {
    uint32_t s;
    uint32_t next() {
        s ^= s << 13;
        s ^= s >> 17;
        s ^= s << 5;
        return s;
    }
};
