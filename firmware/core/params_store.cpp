#include "params_store.h"

#include "frame.h"
#include "tables_gen.h"

namespace wrist {

int8_t param_index(uint16_t id) {
  for (uint8_t i = 0; i < proto::kParamCount; ++i) {
    if (proto::param_id_at(i) == id) return static_cast<int8_t>(i);
  }
  return -1;
}

bool param_in_range(uint16_t id, int32_t raw) {
  proto::ParamInfo info;
  if (!proto::param_info(id, info)) return false;
  return raw >= info.min_raw && raw <= info.max_raw;
}

namespace {

void build(uint8_t* b, const int32_t* values, uint32_t config_hash) {
  proto::put_u16(b + 0, kParamBlockMagic);
  b[2] = kParamBlockVersion;
  b[3] = proto::kParamCount;
  proto::put_u32(b + 4, proto::kProtocolHash);
  proto::put_u32(b + 8, config_hash);
  for (uint8_t i = 0; i < proto::kParamCount; ++i) {
    proto::put_u32(b + 12 + 4 * i, static_cast<uint32_t>(values[i]));
  }
  const uint16_t n = static_cast<uint16_t>(kParamBlockSize - 2u);
  uint16_t crc = kCrcInit;
  for (uint16_t i = 0; i < n; ++i) crc = crc16_update(crc, b[i]);
  proto::put_u16(b + n, crc);
}

}  // namespace

StoreResult params_save(const ParamStorage& s, const int32_t* values, uint32_t config_hash) {
  if (!s.read || !s.write || s.size < kParamBlockSize) return StoreResult::kIoError;
  uint8_t b[kParamBlockSize];
  build(b, values, config_hash);
  if (!s.write(s.ctx, 0, b, kParamBlockSize)) return StoreResult::kIoError;
  uint8_t back[kParamBlockSize];
  if (!s.read(s.ctx, 0, back, kParamBlockSize)) return StoreResult::kIoError;
  for (uint16_t i = 0; i < kParamBlockSize; ++i) {
    if (back[i] != b[i]) return StoreResult::kVerify;
  }
  return StoreResult::kOk;
}

StoreResult params_load(const ParamStorage& s, int32_t* values, uint32_t config_hash) {
  if (!s.read || s.size < kParamBlockSize) return StoreResult::kIoError;
  uint8_t b[kParamBlockSize];
  if (!s.read(s.ctx, 0, b, kParamBlockSize)) return StoreResult::kIoError;
  bool blank = true;
  for (uint16_t i = 0; i < kParamBlockSize; ++i) {
    if (b[i] != 0xFFu) {
      blank = false;
      break;
    }
  }
  if (blank) return StoreResult::kBlank;
  if (proto::get_u16(b) != kParamBlockMagic) return StoreResult::kBadMagic;
  const uint16_t n = static_cast<uint16_t>(kParamBlockSize - 2u);
  uint16_t crc = kCrcInit;
  for (uint16_t i = 0; i < n; ++i) crc = crc16_update(crc, b[i]);
  if (proto::get_u16(b + n) != crc) return StoreResult::kBadCrc;
  if (b[2] != kParamBlockVersion || b[3] != proto::kParamCount || proto::get_u32(b + 4) != proto::kProtocolHash)
    return StoreResult::kBadVersion;
  if (proto::get_u32(b + 8) != config_hash) return StoreResult::kBadConfig;
  int32_t tmp[proto::kParamCount];
  for (uint8_t i = 0; i < proto::kParamCount; ++i) {
    tmp[i] = static_cast<int32_t>(proto::get_u32(b + 12 + 4 * i));
    if (!param_in_range(proto::param_id_at(i), tmp[i])) return StoreResult::kBadValue;
  }
  for (uint8_t i = 0; i < proto::kParamCount; ++i) values[i] = tmp[i];
  return StoreResult::kOk;
}

}  // namespace wrist
