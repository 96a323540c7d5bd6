// One side of the differential check (device_diff.sh): a wrist::Device (the base commit's, compiled
// with -Dwrist=wrist_old, or this tree's) behind functions named SIDE##x.
#define private public
#include "device.h"
#undef private
#include <string.h>

#define CAT2(a, b) a##b
#define CAT(a, b) CAT2(a, b)
#define FN(x) CAT(SIDE, x)

namespace {
wrist::Device dev;
uint8_t eeprom[1024];
bool ee_read(void*, uint16_t addr, uint8_t* dst, uint16_t n) {
  memcpy(dst, eeprom + addr, n);
  return true;
}
bool ee_write(void*, uint16_t addr, const uint8_t* src, uint16_t n) {
  memcpy(eeprom + addr, src, n);
  return true;
}
template <class T>
void put(uint8_t*& o, const T& v) {
  memcpy(o, &v, sizeof v);
  o += sizeof v;
}
}  // namespace

void FN(init)(uint8_t delay) {
  memset(eeprom, 0xFF, sizeof eeprom);
  wrist::DeviceBoard b;
  b.storage.size = sizeof eeprom;
  b.storage.read = ee_read;
  b.storage.write = ee_write;
  b.actuation_delay = delay;
  dev.init(b);
}
void FN(rx)(const uint8_t* p, uint8_t n, uint32_t now) { dev.rx_bytes(p, n, now); }
void FN(tick)(uint32_t now) { dev.tick(now); }
void FN(overrun)() { dev.note_tick_overrun(); }
bool FN(bg_pending)() { return dev.background_pending(); }
void FN(bg)() { dev.background(); }
uint16_t FN(tx)(uint8_t* dst, uint16_t max) { return dev.tx_read(dst, max); }
// Everything observable (and the reference itself): its bytes into out; their count.
size_t FN(snap)(uint8_t* out) {
  uint8_t* o = out;
  put(o, dev.state_);
  put(o, dev.faults_);
  put(o, dev.drivers_);
  put(o, dev.t_count_);
  put(o, dev.t_head_);
  for (uint16_t i = 0; i < dev.t_count_; ++i) {
    const wrist::TargetPoint& t = dev.targets_[(dev.t_head_ + i) % wrist::kTargetCapacity];
    put(o, t.t_us);
    put(o, t.a[0]);
    put(o, t.a[1]);
  }
  for (int a = 0; a < wrist::kAxes; ++a) {
    put(o, dev.in_.ref[a].pos.raw);
    put(o, dev.in_.ref[a].vel.raw);
    put(o, dev.in_.ref[a].acc.raw);
    put(o, dev.hold_pos_[a].raw);
  }
  for (int m = 0; m < wrist::kMotors; ++m) put(o, dev.steps_[m]);
  const wrist::TickOutput& t = dev.out_;
  for (int a = 0; a < wrist::kAxes; ++a) {
    put(o, t.force[a].raw);
    put(o, t.sigma[a].raw);
    put(o, t.theta[a].raw);
    put(o, t.omega[a].raw);
  }
  for (int m = 0; m < wrist::kMotors; ++m) {
    put(o, t.tension[m].raw);
    put(o, t.steps[m]);
  }
  put(o, t.flags);
  put(o, dev.kind_);
  memcpy(o, &dev.p_, sizeof dev.p_);  // the controller's whole parameter block
  o += sizeof dev.p_;
  memcpy(o, dev.values_, sizeof dev.values_);
  o += sizeof dev.values_;
  put(o, dev.duplicates_);
  put(o, dev.tx_dropped_);
  put(o, dev.last_feedback_us_);
  put(o, dev.last_frame_us_);
  memcpy(o, eeprom, sizeof eeprom);
  o += sizeof eeprom;
  return static_cast<size_t>(o - out);
}
