// The native board layer: wrist::Device (firmware/core/device.h) on the host, with a simulated
// clock (1 kHz ticks, MCU time = ticks * 1000 us), byte streams instead of the USART, pins
// recorded instead of toggled, a byte array as EEPROM, and the C++ plant of sim/ moved by the
// motors' step targets exactly as the lockstep SIL does (each motor spreads its steps evenly
// over the tick; spool = steps / steps_per_m; tendon tensions from the spools).
//
// C ABI for Python (wristctl.vdev loads it through ctypes from the package's native library):
//   void* wr_dev_new(params, nparams, plant, steps_per_m, substeps, tanh, dl, tmb, config_hash)
//                                           params, tables: NULL = generated (tables given: all three,
//                                           owned by the caller for the handle's life; their sizes
//                                           follow params' dl_half and tmb_half); config_hash: hello's
//   void  wr_dev_free(h)
//   void  wr_dev_reset(h)                   power cycle: RAM state lost, EEPROM kept, clock kept
//   void  wr_dev_feed(h, bytes, n)          bytes received now (between two ticks)
//   int   wr_dev_run(h, n, trace)           n ticks; trace (n x 5 doubles, may be NULL):
//                                           t_s, theta_u, theta_f (true, after the tick), omega_u, omega_f
//   int   wr_dev_read(h, dst, max)          bytes the device sent (the USART's TX), oldest first
//   ... and small getters below (time, pose, tensions, state, faults, pins, EEPROM).
// Only this file allocates (one handle per device); the core never does.
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "../../sim/plant.h"
#include "../../sim/target_delay.h"
#include "../core/device.h"
#include "../core/stepper.h"

#define WR_API extern "C" __attribute__((visibility("default")))

namespace {

const uint16_t kEepromSize = 4096;  // the ATmega2560's EEPROM
const uint32_t kOutSize = 1u << 18;

struct NativeDevice {
  wrist::Device dev;
  wrist::gen::Params params;
  bool has_params;
  wrist::Tables tables;
  bool has_tables;
  uint32_t config_hash;
  uint8_t eeprom[kEepromSize];
  uint32_t eeprom_writes;
  wr_plant plant;
  double x[4];
  double steps_per_m;
  int substeps;
  uint64_t ticks;
  int32_t steps_prev[4];
  // step targets not yet moved to: the Mega's timing (its windows are planned kStepPlanAhead
  // ticks ahead), so that the twin moves when the real board does
  wrsim::TargetDelay<wrist::kStepPlanAhead> pending;
  // pins
  uint8_t enable;
  int8_t dir[4];
  uint32_t pulses[4];
  uint32_t dir_changes[4];
  // TX bytes not yet read by the host side
  uint8_t out[kOutSize];
  uint32_t out_head;
  uint32_t out_len;
  uint32_t out_dropped;
};

bool ee_read(void* ctx, uint16_t addr, uint8_t* dst, uint16_t n) {
  NativeDevice* d = static_cast<NativeDevice*>(ctx);
  if (static_cast<uint32_t>(addr) + n > kEepromSize) return false;
  memcpy(dst, d->eeprom + addr, n);
  return true;
}
bool ee_write(void* ctx, uint16_t addr, const uint8_t* src, uint16_t n) {
  NativeDevice* d = static_cast<NativeDevice*>(ctx);
  if (static_cast<uint32_t>(addr) + n > kEepromSize) return false;
  memcpy(d->eeprom + addr, src, n);
  d->eeprom_writes += n;
  return true;
}

uint32_t now_us(const NativeDevice* d) { return static_cast<uint32_t>(d->ticks * 1000u); }

void boot(NativeDevice* d) {
  wrist::DeviceBoard b;
  b.storage.ctx = d;
  b.storage.size = kEepromSize;
  b.storage.read = ee_read;
  b.storage.write = ee_write;
  b.mcu_clock_hz = 1000000u;  // the simulated clock counts microseconds
  b.board = static_cast<uint8_t>(wrist::proto::Board::kNative);
  b.build_id = 0;
  b.build_flags = 0;
  b.params = d->has_params ? &d->params : nullptr;
  b.tables = d->has_tables ? &d->tables : nullptr;
  b.config_hash = d->config_hash;
  b.actuation_delay = wrist::kStepPlanAhead;  // as on the Mega (firmware/avr/main.cpp)
  d->dev.init(b);
  d->pending.reset(wrist::kStepPlanAhead, d->steps_prev);
}

void drain(NativeDevice* d) {
  while (d->dev.tx_pending()) {
    const uint8_t byte = d->dev.tx_pop();
    if (d->out_len >= kOutSize) {
      ++d->out_dropped;
      continue;
    }
    d->out[(d->out_head + d->out_len) % kOutSize] = byte;
    ++d->out_len;
  }
}

}  // namespace

WR_API void* wr_dev_new(const int32_t* params, int nparams, const wr_plant* plant, double steps_per_m, int substeps,
                        const uint16_t* tanh, const int16_t* dl, const int32_t* tmb, uint32_t config_hash) {
  if (!plant || steps_per_m <= 0.0 || substeps < 1 || substeps > 1000) return nullptr;
  if (params && nparams != wrist::gen::kParamCount) return nullptr;
  if ((tanh || dl || tmb) && !(tanh && dl && tmb && params)) return nullptr;
  NativeDevice* d = new NativeDevice;
  d->has_tables = tanh != nullptr;
  d->tables = wrist::Tables{tanh, dl, tmb, 0, 0};  // (the halves: Device::init, from the params)
  d->config_hash = config_hash;
  memset(d->eeprom, 0xFF, sizeof d->eeprom);  // an erased EEPROM
  d->eeprom_writes = 0;
  d->has_params = params != nullptr;
  d->params = wrist::gen::kDefaultParams;
  if (params) wrist::gen::params_from_array(d->params, params);
  d->plant = *plant;
  for (int i = 0; i < 4; ++i) {
    d->x[i] = 0.0;
    d->steps_prev[i] = 0;
    d->dir[i] = 0;
    d->pulses[i] = 0;
    d->dir_changes[i] = 0;
  }
  d->steps_per_m = steps_per_m;
  d->substeps = substeps;
  d->ticks = 0;
  d->enable = 0;
  d->out_head = 0;
  d->out_len = 0;
  d->out_dropped = 0;
  boot(d);
  drain(d);
  return d;
}

WR_API void wr_dev_free(void* h) { delete static_cast<NativeDevice*>(h); }

WR_API void wr_dev_reset(void* h) {
  NativeDevice* d = static_cast<NativeDevice*>(h);
  boot(d);
  drain(d);
}

WR_API void wr_dev_feed(void* h, const uint8_t* bytes, int n) {
  NativeDevice* d = static_cast<NativeDevice*>(h);
  const uint32_t t = now_us(d);
  for (int i = 0; i < n; ++i) d->dev.rx_byte(bytes[i], t);
  d->dev.background();  // as the AVR main loop does between ticks
  drain(d);
}

WR_API int wr_dev_run(void* h, int n, double* trace) {
  NativeDevice* d = static_cast<NativeDevice*>(h);
  const int S = d->substeps;
  const double dt = 1e-3 / S, inv_spm = 1.0 / d->steps_per_m;
  for (int k = 0; k < n; ++k) {
    d->dev.tick(now_us(d));
    d->dev.background();
    drain(d);
    // the targets the motors move to during this tick: those of kStepPlanAhead ticks ago
    const int32_t* st = d->pending.push(d->dev.steps());
    d->enable = d->dev.drivers_enabled() ? 1 : 0;
    for (int m = 0; m < 4; ++m) {
      const int32_t delta = st[m] - d->steps_prev[m];
      if (delta != 0) {
        const int8_t dir = delta > 0 ? 1 : -1;
        if (dir != d->dir[m]) ++d->dir_changes[m];
        d->dir[m] = dir;
        d->pulses[m] += static_cast<uint32_t>(delta > 0 ? delta : -delta);
      }
    }
    for (int j = 0; j < S; ++j) {
      double sp[4];
      for (int m = 0; m < 4; ++m) {
        const double delta = static_cast<double>(st[m] - d->steps_prev[m]);
        sp[m] = (d->steps_prev[m] + floor(delta * (j + 0.5) / S + 0.5)) * inv_spm;
      }
      wr_plant_rk4(&d->plant, d->x, sp, dt, 1);
    }
    for (int m = 0; m < 4; ++m) d->steps_prev[m] = st[m];
    ++d->ticks;
    if (trace) {
      double* r = trace + 5 * k;
      r[0] = static_cast<double>(d->ticks) * 1e-3;
      r[1] = d->x[0];
      r[2] = d->x[1];
      r[3] = d->x[2];
      r[4] = d->x[3];
    }
    if (!(isfinite(d->x[0]) && isfinite(d->x[1]) && isfinite(d->x[2]) && isfinite(d->x[3]))) return -1;
  }
  return n;
}

WR_API int wr_dev_read(void* h, uint8_t* dst, int max) {
  NativeDevice* d = static_cast<NativeDevice*>(h);
  int n = 0;
  while (n < max && d->out_len > 0) {
    dst[n++] = d->out[d->out_head];
    d->out_head = (d->out_head + 1) % kOutSize;
    --d->out_len;
  }
  return n;
}

WR_API uint32_t wr_dev_now_us(void* h) { return now_us(static_cast<NativeDevice*>(h)); }
WR_API uint64_t wr_dev_ticks(void* h) { return static_cast<NativeDevice*>(h)->ticks; }
WR_API void wr_dev_pose(void* h, double out[4]) { memcpy(out, static_cast<NativeDevice*>(h)->x, sizeof(double) * 4); }
WR_API void wr_dev_set_pose(void* h, const double x[4]) { memcpy(static_cast<NativeDevice*>(h)->x, x, sizeof(double) * 4); }
// The plant's true tendon tensions (N), tendons 1, 2, 4, 5.
WR_API void wr_dev_tensions(void* h, double out[4]) {
  NativeDevice* d = static_cast<NativeDevice*>(h);
  double sp[4];
  for (int m = 0; m < 4; ++m) sp[m] = d->steps_prev[m] / d->steps_per_m;
  wr_plant_tensions(&d->plant, d->x, sp, out);
}
WR_API int wr_dev_state(void* h) { return static_cast<int>(static_cast<NativeDevice*>(h)->dev.state()); }
WR_API int wr_dev_faults(void* h) { return static_cast<NativeDevice*>(h)->dev.faults(); }
WR_API int wr_dev_targets(void* h) { return static_cast<NativeDevice*>(h)->dev.targets_buffered(); }
WR_API int wr_dev_param(void* h, int id, int32_t* out) {
  return static_cast<NativeDevice*>(h)->dev.param(static_cast<uint16_t>(id), *out) ? 1 : 0;
}
// pins: [enable, then per motor: dir (+1/-1/0), step pulses, dir changes, position (steps)]
WR_API void wr_dev_pins(void* h, int32_t out[17]) {
  NativeDevice* d = static_cast<NativeDevice*>(h);
  out[0] = d->enable;
  for (int m = 0; m < 4; ++m) {
    out[1 + 4 * m] = d->dir[m];
    out[2 + 4 * m] = static_cast<int32_t>(d->pulses[m]);
    out[3 + 4 * m] = static_cast<int32_t>(d->dir_changes[m]);
    out[4 + 4 * m] = d->steps_prev[m];
  }
}
// frames_ok, bad_cobs, bad_length, bad_crc, overflow, unknown_id, duplicates, tx_dropped, host-side drops
WR_API void wr_dev_counters(void* h, uint32_t out[9]) {
  NativeDevice* d = static_cast<NativeDevice*>(h);
  const wrist::FrameCounters& c = d->dev.frame_counters();
  out[0] = c.frames_ok;
  out[1] = c.bad_cobs;
  out[2] = c.bad_length;
  out[3] = c.bad_crc;
  out[4] = c.overflow;
  out[5] = c.unknown_id;
  out[6] = d->dev.duplicates();
  out[7] = d->dev.tx_dropped();
  out[8] = d->out_dropped;
}
WR_API int wr_dev_eeprom(void* h, uint8_t* dst, int max) {
  NativeDevice* d = static_cast<NativeDevice*>(h);
  const int n = max < static_cast<int>(kEepromSize) ? max : static_cast<int>(kEepromSize);
  memcpy(dst, d->eeprom, static_cast<size_t>(n));
  return n;
}
WR_API void wr_dev_eeprom_write(void* h, int addr, const uint8_t* src, int n) {
  NativeDevice* d = static_cast<NativeDevice*>(h);
  if (addr < 0 || n < 0 || addr + n > static_cast<int>(kEepromSize)) return;
  memcpy(d->eeprom + addr, src, static_cast<size_t>(n));
}
