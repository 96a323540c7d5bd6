// Tables in flash on the AVR, in ordinary memory elsewhere: one shim, the core stays portable.
#pragma once
#include <stdint.h>

#if defined(__AVR__)
#include <avr/pgmspace.h>
#define WRIST_PROGMEM PROGMEM
namespace wrist {
inline uint16_t rd_u16(const uint16_t* p) { return static_cast<uint16_t>(pgm_read_word(p)); }
inline int16_t rd_i16(const int16_t* p) { return static_cast<int16_t>(pgm_read_word(p)); }
inline int32_t rd_i32(const int32_t* p) { return static_cast<int32_t>(pgm_read_dword(p)); }
}  // namespace wrist
#else
#define WRIST_PROGMEM
namespace wrist {
inline uint16_t rd_u16(const uint16_t* p) { return *p; }
inline int16_t rd_i16(const int16_t* p) { return *p; }
inline int32_t rd_i32(const int32_t* p) { return *p; }
}  // namespace wrist
#endif
