// Parameter storage of the command layer: the protocol parameters (protocol/messages.toml,
// [[param]]) as one versioned, CRC-checked block in non-volatile memory.
//
// Storage is abstract (a context pointer and two functions, no virtual calls, so no C++
// runtime on the AVR): EEPROM there (firmware/avr), a byte array natively (firmware/native).
//
// Block layout (little-endian, kParamBlockSize bytes at address 0):
//   0  magic        u16  0x5057 ("WP")
//   2  version      u8   kParamBlockVersion
//   3  count        u8   proto::kParamCount
//   4  proto_hash   u32  proto::kProtocolHash (the parameter table the values belong to)
//   8  config_hash  u32  the wrist config the firmware was built for (DeviceBoard::config_hash)
//  12  values       i32[count], raw, in proto::param_id_at(i) order
//  12+4*count crc   u16  CRC-16/IBM-3740 over bytes 0 .. 11+4*count
// A block that fails any check (or holds a value outside its parameter's range) is not used:
// the caller keeps its defaults. A blank block (every byte 0xFF, never saved) is reported
// apart, so that a fresh board is not flagged as having lost its parameters.
#ifndef WRIST_PARAMS_STORE_H
#define WRIST_PARAMS_STORE_H

#include <stdint.h>

#include "protocol_gen.h"

namespace wrist {

struct ParamStorage {
  void* ctx = nullptr;
  uint16_t size = 0;  // bytes available
  // Both return false on an I/O error. read/write n bytes at addr. nullptr: no storage.
  bool (*read)(void* ctx, uint16_t addr, uint8_t* dst, uint16_t n) = nullptr;
  bool (*write)(void* ctx, uint16_t addr, const uint8_t* src, uint16_t n) = nullptr;
};

constexpr uint16_t kParamBlockMagic = 0x5057u;
constexpr uint8_t kParamBlockVersion = 1;
constexpr uint16_t kParamBlockSize = static_cast<uint16_t>(12u + 4u * proto::kParamCount + 2u);

enum class StoreResult : uint8_t {
  kOk = 0,
  kBlank,       // never written (all 0xFF)
  kIoError,     // no storage, too small, or a read/write failed
  kBadMagic,
  kBadVersion,  // version, count or protocol hash differ
  kBadConfig,   // saved for another wrist config
  kBadCrc,
  kBadValue,    // a value outside its parameter's range
  kVerify,      // save: the read-back differs
};

// Index of a parameter id in the block (0 .. kParamCount-1), or -1.
int8_t param_index(uint16_t id);

// Write values (kParamCount raw values in block order) and read them back.
StoreResult params_save(const ParamStorage& s, const int32_t* values, uint32_t config_hash);
// Read and check the block; values is written only when the result is kOk.
StoreResult params_load(const ParamStorage& s, int32_t* values, uint32_t config_hash);
// Check a raw value against its parameter's range (param_info); false for an unknown id.
bool param_in_range(uint16_t id, int32_t raw);

}  // namespace wrist

#endif  // WRIST_PARAMS_STORE_H
