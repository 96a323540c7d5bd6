#include "device.h"
#include "device_util.h"
#include <stddef.h>  // offsetof (the telemetry fields)
#include <string.h>  // memcpy (tx_read)

namespace wrist {

using proto::Error;
using proto::Fault;
using proto::Param;
using proto::State;
using namespace device_util;

namespace {

// ---- conversions (set-up time only: int64 allowed, never in the per-tick path) -----------------
bool fit16(int64_t v, int16_t& out) {
  if (v < -32768 || v > 32767) return false;
  out = static_cast<int16_t>(v);
  return true;
}
// q16 value -> K<F> mantissa, F <= 16: round(v / 2^(16-F)).
template <int F>
bool q16_to_k(int32_t v, K<F>& k) {
  static_assert(F <= 16, "use a product for F > 16");
  return fit16(div_round(v, p2(16 - F)), k.raw);
}
int32_t clamp_param(uint16_t id, int64_t v) {
  proto::ParamInfo info;
  if (!proto::param_info(id, info)) return 0;
  if (v < info.min_raw) return info.min_raw;
  if (v > info.max_raw) return info.max_raw;
  return static_cast<int32_t>(v);
}
int64_t steps_per_m(const gen::Params& p) { return static_cast<int64_t>(p.act_steps_per_m.raw) * 8; }

// The default raw value of a protocol parameter, derived from the controller's block (the
// block is generated from the wrist config, so the config stays the one truth).
int32_t default_raw(uint16_t id, const gen::Params& b) {
  int32_t raw = 0;
  if (proto::param_table_default(id, raw)) return raw;
  const int64_t m = b.s_m.raw > 0 ? b.s_m.raw : 1;
  int64_t v = 0;
  switch (static_cast<Param>(id)) {
    case Param::kSmcPaperP1:
    case Param::kSmcSgnP1: v = static_cast<int64_t>(b.sp_p1.raw) * p2(10); break;
    case Param::kSmcPaperP2:
    case Param::kSmcSgnP2: v = static_cast<int64_t>(b.sp_p2.raw) * p2(6); break;
    case Param::kSmcPaperP3:
    case Param::kSmcSgnP3: v = div_round(static_cast<int64_t>(b.sp_b.raw) * b.sp_p2.raw * p2(6) * p2(7), m); break;
    case Param::kSmcLam: v = static_cast<int64_t>(b.s_lam.raw) * p2(8); break;
    case Param::kSmcKi: v = static_cast<int64_t>(b.s_ki.raw) * p2(12); break;
    case Param::kSmcEta: v = div_round(static_cast<int64_t>(b.s_meta.raw) * p2(23), m); break;
    case Param::kSmcPhi: v = b.s_inv_phi.raw > 0 ? div_round(p2(27), b.s_inv_phi.raw) : 0; break;
    case Param::kPidKp: v = static_cast<int64_t>(b.pid_kp.raw) * p2(8); break;
    case Param::kPidKi: v = static_cast<int64_t>(b.pid_ki.raw) * p2(8); break;
    case Param::kPidKd: v = static_cast<int64_t>(b.pid_kd.raw) * p2(6); break;
    case Param::kPidDerivativeFilterS:
      v = b.pid_alpha.raw > 0 ? div_round(p2(16) * (p2(15) - b.pid_alpha.raw), 1000 * static_cast<int64_t>(b.pid_alpha.raw)) : 0;
      break;
    case Param::kLimitAngleMax: v = rshr32<12>(b.angle_max.raw); break;
    case Param::kLimitForceMax: v = rshr32<8>(b.force_max.raw); break;
    case Param::kLimitTensionMax: v = rshr32<8>(b.act_tmax.raw); break;
    case Param::kLimitTendonSpeedMax: v = div_round(static_cast<int64_t>(b.act_vmax.raw) * 1000, steps_per_m(b)); break;
    case Param::kLimitTendonAccelMax: v = div_round(static_cast<int64_t>(b.act_amax.raw) * 1000000, steps_per_m(b)); break;
    case Param::kActuationPretension: v = rshr32<8>(b.act_pre.raw); break;
    default: v = 0; break;
  }
  return clamp_param(id, v);
}

int32_t get(const int32_t* values, Param id) {
  const int8_t i = param_index(static_cast<uint16_t>(id));
  return i < 0 ? 0 : values[i];
}

bool apply_paper(const int32_t* values, bool sgn, gen::Params& p) {
  const int64_t P1 = get(values, sgn ? Param::kSmcSgnP1 : Param::kSmcPaperP1);
  const int64_t P2 = get(values, sgn ? Param::kSmcSgnP2 : Param::kSmcPaperP2);
  const int64_t P3 = get(values, sgn ? Param::kSmcSgnP3 : Param::kSmcPaperP3);
  if (P2 <= 0) return false;
  bool ok = fit16(div_round(P1, p2(10)), p.sp_p1.raw);
  ok = fit16(div_round(P2, p2(6)), p.sp_p2.raw) && ok;
  ok = fit16(div_round(p.s_m.raw * P1, P2 * p2(7)), p.sp_a.raw) && ok;
  ok = fit16(div_round(p.s_m.raw * P3, P2 * p2(7)), p.sp_b.raw) && ok;
  return ok;
}

// w's clamp (Q20): ki times the integral's former clamp min(7.9 rad s, force_max / (m ki)), i.e.
// min(7.9 ki, force_max / m), at most 2047 rad/s (as wristctl.firmware.tables derives it)
bool apply_w_max(const int32_t* values, gen::Params& p) {
  const int64_t ki = get(values, Param::kSmcKi);
  if (ki <= 0 || p.s_m.raw <= 0) {
    p.s_w_max.raw = 0;
    return true;
  }
  const int64_t wf = div_round(static_cast<int64_t>(p.force_max.raw) * p2(14), p.s_m.raw);  // force_max / m
  const int64_t wk = div_round(ki * 2120640102LL, p2(24));  // ki (Q16) times 7.9 rad s (Q28)
  int64_t w = wf < wk ? wf : wk;
  if (w > 2047LL * p2(20)) w = 2047LL * p2(20);
  return fit32(w, p.s_w_max.raw);
}

inline int16_t sat16(int32_t v) {
  return static_cast<int16_t>(v > 32767 ? 32767 : (v < -32768 ? -32768 : v));
}
// sat16(rshr32<S>(v)) without a 32-bit shift loop: the saturated cases first, then the rounded
// value fits 16 bits after a short left shift (S >= 9: at most 7 one-bit steps).
template <int S>
int16_t sat16_rshr(int32_t v) {
  static_assert(S >= 9 && S <= 16, "shift range");
  constexpr int32_t half = static_cast<int32_t>(1) << (S - 1);
  constexpr int32_t hi = (static_cast<int32_t>(32768) << S) - half;     // round(v / 2^S) > 32767 from here
  constexpr int32_t lo = -(static_cast<int32_t>(32768) << S) - half;    // < -32768 below this
  if (v >= hi) return 32767;
  if (v < lo) return -32768;
  const uint32_t u = static_cast<uint32_t>(v + half) << (16 - S);
  return static_cast<int16_t>(static_cast<uint16_t>(u >> 16));
}
inline int16_t angle_to16(Angle a) { return sat16(rshr32<14>(a.raw)); }
inline int32_t ms_to_us(int32_t ms) { return ms * 1000; }
// q16 seconds -> microseconds
inline uint32_t q16s_to_us(int32_t q) { return static_cast<uint32_t>((static_cast<int64_t>(q) * 1000000 + 32768) >> 16); }


}  // namespace

// ---------------------------------------------------------------------------------------------
Device::Device() : rx_(proto::Accept::kHostToMcu) {}

void Device::init(const DeviceBoard& board) {
  board_ = board;
  p_ = board.params ? *board.params : gen::kDefaultParams;
  tables_ = board.tables ? *board.tables : default_tables();
  tables_.dl_half = static_cast<int16_t>(p_.dl_half);
  tables_.tmb_half = static_cast<int16_t>(p_.tmb_half);
  kind_ = ControllerKind::SmcPaper;
  ctl_.init(&p_, &tables_, kind_);
  ctl_.set_actuation_delay(board.actuation_delay);
  rx_ = FrameParser(proto::Accept::kHostToMcu);
  state_ = State::kIdle;
  faults_ = 0;
  drivers_ = false;
  relax_disable_ = false;
  fault_t_us_ = 0;
  hold_phase_ = false;
  now_us_ = 0;
  tick_count_ = 0;
  have_time_ = false;
  last_frame_us_ = 0;
  last_feedback_us_ = 0;
  cam_.valid = 0;
  cam_.capture_us = 0;
  cam_.angle[0] = Angle{0};
  cam_.angle[1] = Angle{0};
  t_head_ = 0;
  t_count_ = 0;
  for (int a = 0; a < kAxes; ++a) {
    hold_pos_[a] = Angle{0};
    hold_ref(last_ref_[a], hold_pos_[a]);
  }
  for (Segment& g : seg_) {
    g = Segment();  // (not live, not ready)
  }
  cur_ = 0;
  for (int a = 0; a < kAxes; ++a) {
    out_.force[a] = Force{0};
    out_.sigma[a] = Sigma{0};
    out_.theta[a] = Angle{0};
    out_.omega[a] = Rate{0};
  }
  for (int m = 0; m < kMotors; ++m) {
    out_.tension[m] = p_.act_pre;
    out_.steps[m] = 0;
    steps_[m] = 0;
  }
  out_.flags = 0;
  dup_valid_ = false;
  dup_seq_ = 0;
  dup_crc_ = 0;
  dup_reply_id_ = 0;
  dup_req_id_ = 0;
  dup_error_ = 0;
  dup_detail_ = 0;
  duplicates_ = 0;
  rx_overrun_ = 0;
  tx_dropped_ = 0;
  tx_head_ = 0;
  tx_tail_ = 0;
  tx_seq_ = 0;
  tel_pending_ = false;
  tel_seq_ = 0;
  tel_pos_ = 0;
  tel_t_us_ = 0;
  tel_faults_ = 0;
  tel_state_ = State::kIdle;
  tel_targets_ = 0;

  load_defaults();
  if (board_.storage.read) {
    int32_t loaded[proto::kParamCount];
    const StoreResult r = params_load(board_.storage, loaded, board_.config_hash);
    if (r == StoreResult::kOk) {
      for (uint8_t i = 0; i < proto::kParamCount; ++i) values_[i] = loaded[i];
      paper_cache_all();
      apply_all();
    } else if (r != StoreResult::kBlank) {
      latch(Fault::kParamsDefault, 255, static_cast<int32_t>(r) * 65536, 0);
    }
  }
}

// ---- parameters --------------------------------------------------------------------------------
void Device::load_defaults() {
  const gen::Params& base = board_.params ? *board_.params : gen::kDefaultParams;
  p_ = base;
  for (uint8_t i = 0; i < proto::kParamCount; ++i) values_[i] = default_raw(proto::param_id_at(i), base);
  refresh();
  paper_cache_all();
}

void Device::apply_all() {
  const gen::Params& base = board_.params ? *board_.params : gen::kDefaultParams;
  gen::Params p = base;
  for (uint8_t i = 0; i < proto::kParamCount; ++i) {
    const uint16_t id = proto::param_id_at(i);
    if (values_[i] != default_raw(id, base)) {
      if (!apply_param(id, values_, p)) return;  // keep the current block (values were range-checked)
    }
  }
  p_ = p;
  refresh();
}

int32_t Device::value(Param id) const { return get(values_, id); }

void Device::refresh() {
  act_params_changed();  // (after every write of p_: the controller's act_steps keeps its limits)
  host_us_ = static_cast<uint32_t>(ms_to_us(value(Param::kWatchdogHostMs)));
  feedback_us_ = static_cast<uint32_t>(ms_to_us(value(Param::kWatchdogFeedbackMs)));
  hold_us_ = static_cast<uint32_t>(ms_to_us(value(Param::kWatchdogHoldMs)));
  underrun_us_ = static_cast<uint32_t>(ms_to_us(value(Param::kWatchdogTargetUnderrunMs)));
  const int32_t div = value(Param::kTelemetryDivider);
  divider_ = static_cast<uint16_t>(div > 0 ? div : 1);
  // on_feedback's quality gate: q / 255 < min_quality (q16), i.e. q * 65536 < min_quality * 255
  // (the product modulo 2^32, as a signed number)
  min_quality255_ = static_cast<int32_t>(static_cast<uint32_t>(value(Param::kCameraMinQuality)) * 255u);
  max_age_us_ = q16s_to_us(value(Param::kCameraMaxAgeS));
  max_jump_ = value(Param::kCameraMaxJump) * 4096;  // q16 -> Q28
}

// apply_paper(values_, sgn, p) for both sets, kept for start_trajectory (its int64 divisions are
// thousands of cycles on the AVR). It depends on values_ and p.s_m only, and s_m is no parameter:
// it is the base block's (board_.params or the defaults) in every block p_ is ever set to.
void Device::paper_set(const gen::Params& p, PaperSet& c) {
  c.p1 = p.sp_p1.raw;
  c.p2 = p.sp_p2.raw;
  c.a = p.sp_a.raw;
  c.b = p.sp_b.raw;
}
void Device::paper_cache(bool sgn) {
  gen::Params tmp = p_;
  PaperSet& c = paper_[sgn ? 1 : 0];
  c.ok = apply_paper(values_, sgn, tmp);
  paper_set(tmp, c);
}
void Device::paper_cache_all() {
  paper_cache(false);
  paper_cache(true);
}

bool Device::param(uint16_t id, int32_t& raw) const {
  const int8_t i = param_index(id);
  if (i < 0) return false;
  raw = values_[i];
  return true;
}

bool Device::apply_param(uint16_t id, const int32_t* v, gen::Params& p, PaperSet* paper) const {
  const int32_t x = get(v, static_cast<Param>(id));
  const int64_t m = p.s_m.raw;
  const bool sgn = kind_ == ControllerKind::SmcSgn;
  switch (static_cast<Param>(id)) {
    case Param::kSmcPaperP1:
    case Param::kSmcPaperP2:
    case Param::kSmcPaperP3: {
      gen::Params tmp = p;  // checks that the set fits even when it is not the active one
      if (!apply_paper(v, false, tmp)) return false;
      if (!sgn) p = tmp;
      if (paper) paper_set(tmp, *paper);
      return true;
    }
    case Param::kSmcSgnP1:
    case Param::kSmcSgnP2:
    case Param::kSmcSgnP3: {
      gen::Params tmp = p;
      if (!apply_paper(v, true, tmp)) return false;
      if (sgn) p = tmp;
      if (paper) paper_set(tmp, *paper);
      return true;
    }
    case Param::kSmcLam:
      return q16_to_k(x, p.s_lam) && fit16(div_round(m * x, p2(23)), p.s_mlam.raw);
    case Param::kSmcKi:
      // (s_kidt: ki (Q16) times dt = 1 ms in K<14>)
      return q16_to_k(x, p.s_ki) && fit16(div_round(m * x, p2(25)), p.s_mki.raw) &&
             fit16(div_round(x, 4000), p.s_kidt.raw) && apply_w_max(v, p);
    case Param::kSmcEta: return fit16(div_round(m * x, p2(23)), p.s_meta.raw);
    case Param::kSmcPhi: return x > 0 && fit16(div_round(p2(27), x), p.s_inv_phi.raw);
    case Param::kPidKp: return q16_to_k(x, p.pid_kp);
    case Param::kPidKi: return q16_to_k(x, p.pid_ki);
    case Param::kPidKd: return q16_to_k(x, p.pid_kd);
    case Param::kPidDerivativeFilterS:
      return fit16(div_round(p2(15) * p2(16), 1000 * static_cast<int64_t>(x) + p2(16)), p.pid_alpha.raw);
    case Param::kLimitAngleMax: return fit32(static_cast<int64_t>(x) * p2(12), p.angle_max.raw);
    case Param::kLimitForceMax:
      return fit32(static_cast<int64_t>(x) * p2(8), p.force_max.raw) && apply_w_max(v, p);
    case Param::kLimitTensionMax: return fit32(static_cast<int64_t>(x) * p2(8), p.act_tmax.raw);
    case Param::kLimitTendonSpeedMax: return fit32(div_round(x * steps_per_m(p), 1000), p.act_vmax.raw);
    case Param::kLimitTendonAccelMax: return fit32(div_round(x * steps_per_m(p), 1000000), p.act_amax.raw);
    case Param::kActuationPretension: return fit32(static_cast<int64_t>(x) * p2(8), p.act_pre.raw);
    default: return true;  // device-level parameters: read where they are used
  }
}

// ---- receive and dispatch ------------------------------------------------------------------------
void Device::rx_byte(uint8_t byte, uint32_t now_us) { rx_bytes(&byte, 1, now_us); }

// Most chunks lie inside a frame: rx_.take() copies them without a call; the next most common
// ends with its frame's delimiter (feed()'s next step there is end_piece()); the rest go through
// rx_bytes_rest.
void Device::rx_bytes(const uint8_t* data, uint8_t n, uint32_t now_us) {
  const uint8_t k = rx_.take(data, n);
  if (k == n) return;
  if (k + 1 == n && data[k] == 0) {
    if (rx_.end_piece()) dispatch(now_us);
    return;
  }
  rx_bytes_rest(data + k, static_cast<uint8_t>(n - k), now_us);
}

void Device::rx_bytes_rest(const uint8_t* data, uint8_t n, uint32_t now_us) {
  const uint8_t* const end = data + n;
  while (data != end && rx_.feed(data, end)) dispatch(now_us);
}

inline void Device::dispatch(uint32_t now_us) {
  if (rx_.id() == proto::Feedback::kId) {  // the frequent one (1 kHz): not through on_frame's prologue
    last_frame_us_ = now_us;
    on_feedback(rx_.payload(), rx_.payload_len(), now_us);
  } else {
    on_frame(now_us);
  }
}

void Device::on_frame(uint32_t now_us) {
  const uint8_t id = rx_.id();
  last_frame_us_ = now_us;
  if (id == proto::Feedback::kId) {  // (rx_bytes takes these itself) it changes nothing the queued telemetry reports
    on_feedback(rx_.payload(), rx_.payload_len(), now_us);
    return;
  }
  flush_telemetry();  // before a command changes what the queued frame reports
  const uint8_t seq = rx_.seq();
  const uint8_t* p = rx_.payload();
  const uint8_t n = rx_.payload_len();
  switch (id) {
    case proto::Hello::kId: {
      proto::Hello h;
      if (!proto::decode(p, n, h)) return;
      if (h.protocol_version != proto::kProtocolVersion) {
        reply_nack(seq, id, Error::kVersionMismatch, proto::kProtocolVersion);
        return;
      }
      dup_valid_ = false;
      proto::HelloReply r;
      r.req_seq = seq;
      r.protocol_version = proto::kProtocolVersion;
      r.protocol_hash = proto::kProtocolHash;
      r.fw_major = kFwMajor;
      r.fw_minor = kFwMinor;
      r.fw_patch = kFwPatch;
      r.build_id = board_.build_id;
      r.build_flags = board_.build_flags;
      r.board = board_.board;
      r.mcu_clock_hz = board_.mcu_clock_hz;
      r.config_hash = board_.config_hash;
      r.target_capacity = kTargetCapacity;
      r.state = static_cast<uint8_t>(state_);
      r.faults = faults_;
      send(r, false);
      return;
    }
    case proto::Ping::kId: {
      proto::Ping q;
      if (!proto::decode(p, n, q)) return;
      proto::Pong r;
      r.req_seq = seq;
      r.host_time_us = q.host_time_us;
      r.mcu_time_us = now_us;
      send(r, false);
      return;
    }
    case proto::GetParam::kId: {
      proto::GetParam q;
      if (!proto::decode(p, n, q)) return;
      int32_t raw = 0;
      if (!param(q.param_id, raw)) {
        reply_nack(seq, id, Error::kUnknownParam, q.param_id);
        return;
      }
      proto::ParamValue r;
      r.req_seq = seq;
      r.param_id = q.param_id;
      r.value = raw;
      send(r, false);
      return;
    }
    case proto::GetCounters::kId: {
      const FrameCounters& c = rx_.counters();
      proto::ErrorCounters r;
      r.req_seq = seq;
      r.frames_ok = c.frames_ok;
      r.bad_cobs = c.bad_cobs;
      r.bad_length = c.bad_length;
      r.bad_crc = c.bad_crc;
      r.overflow = c.overflow;
      r.unknown_id = c.unknown_id;
      r.duplicates = duplicates_;
      r.rx_overrun = rx_overrun_;
      r.tx_dropped = tx_dropped_;
      send(r, false);
      return;
    }
    default:
      break;
  }
  if (!proto::is_acked(id)) return;  // (the parser accepts only ids of the table)
  if (dup_valid_ && seq == dup_seq_ && rx_.crc() == dup_crc_) {
    ++duplicates_;
    send_cached();
    return;
  }
  uint16_t detail = 0;
  const Error e = exec_command(id, p, n, now_us, detail);
  dup_valid_ = true;
  dup_seq_ = seq;
  dup_crc_ = rx_.crc();
  dup_req_id_ = id;
  dup_error_ = static_cast<uint8_t>(e);
  if (e == Error::kOk) {
    dup_reply_id_ = proto::Ack::kId;
    dup_detail_ = static_cast<uint16_t>(kTargetCapacity - t_count_);
  } else {
    dup_reply_id_ = proto::Nack::kId;
    dup_detail_ = detail;
  }
  send_cached();
}

void Device::send_cached() {
  if (dup_reply_id_ == proto::Ack::kId) {
    proto::Ack a;
    a.req_seq = dup_seq_;
    a.req_id = dup_req_id_;
    a.target_free = dup_detail_;
    send(a, false);
  } else {
    proto::Nack r;
    r.req_seq = dup_seq_;
    r.req_id = dup_req_id_;
    r.error = dup_error_;
    r.detail = dup_detail_;
    send(r, false);
  }
}

void Device::reply_nack(uint8_t req_seq, uint8_t req_id, Error e, uint16_t detail) {
  proto::Nack r;
  r.req_seq = req_seq;
  r.req_id = req_id;
  r.error = static_cast<uint8_t>(e);
  r.detail = detail;
  send(r, false);
}

void Device::reply_ack(uint8_t req_seq, uint8_t req_id) {
  proto::Ack a;
  a.req_seq = req_seq;
  a.req_id = req_id;
  a.target_free = static_cast<uint16_t>(kTargetCapacity - t_count_);
  send(a, false);
}

namespace {
constexpr uint16_t kStateFaultMask = static_cast<uint16_t>(~proto::mask_of(Fault::kParamsDefault));
bool relaxed(const int32_t* s) {
  for (int m = 0; m < kMotors; ++m)
    if (s[m] != 0) return false;
  return true;
}
}  // namespace

Error Device::exec_command(uint8_t id, const uint8_t* p, uint8_t n, uint32_t now_us, uint16_t& detail) {
  switch (id) {
    case proto::SetParam::kId:
      return cmd_set_param(p, n, detail);
    case proto::ParamSave::kId: {
      if (state_ == State::kArmed || state_ == State::kRunning) return Error::kBadState;
      const StoreResult r = params_save(board_.storage, values_, board_.config_hash);
      detail = static_cast<uint16_t>(r);
      return r == StoreResult::kOk ? Error::kOk : Error::kEeprom;
    }
    case proto::ParamLoad::kId: {
      proto::ParamLoad m;
      if (!proto::decode(p, n, m)) return Error::kBadField;
      if (state_ == State::kArmed || state_ == State::kRunning) return Error::kBadState;
      if (m.source == static_cast<uint8_t>(proto::ParamSource::kDefaults)) {
        load_defaults();
        return Error::kOk;
      }
      if (m.source != static_cast<uint8_t>(proto::ParamSource::kEeprom)) return Error::kBadField;
      int32_t loaded[proto::kParamCount];
      const StoreResult r = params_load(board_.storage, loaded, board_.config_hash);
      detail = static_cast<uint16_t>(r);
      if (r != StoreResult::kOk) return Error::kEeprom;
      for (uint8_t i = 0; i < proto::kParamCount; ++i) values_[i] = loaded[i];
      paper_cache_all();
      apply_all();
      return Error::kOk;
    }
    case proto::Arm::kId:
      if (faults_ & kStateFaultMask) {
        detail = faults_;
        return Error::kFaultLatched;
      }
      if (state_ != State::kIdle) return Error::kBadState;
      if (!relaxed(steps_)) return Error::kBadState;  // still relaxing after a disarm
      enter_armed(true);
      return Error::kOk;
    case proto::Disarm::kId:
      if (state_ == State::kFault) {
        detail = faults_;
        return Error::kFaultLatched;
      }
      if (state_ != State::kIdle) enter_idle();
      return Error::kOk;
    case proto::StartTrajectory::kId:
      return cmd_start(p, n, now_us, detail);
    case proto::Targets::kId:
      return cmd_targets(p, n, now_us, detail);
    case proto::Stop::kId:
      if (state_ == State::kRunning) {
        for (int a = 0; a < kAxes; ++a) {
          hold_pos_[a] = last_ref_[a].pos;
        }
        clear_targets();
        state_ = State::kArmed;
      }
      return Error::kOk;
    case proto::Estop::kId:
      latch(Fault::kEstop, 255, 0, now_us);
      return Error::kOk;
    case proto::ClearFault::kId: {
      proto::ClearFault m;
      if (!proto::decode(p, n, m)) return Error::kBadField;
      const uint16_t persist = static_cast<uint16_t>(m.mask & faults_);
      if (fault_cause_persists(persist)) {
        detail = persist;
        return Error::kBadState;
      }
      faults_ = static_cast<uint16_t>(faults_ & ~m.mask);
      if (state_ == State::kFault && (faults_ & kStateFaultMask) == 0) {
        state_ = State::kIdle;
        clear_targets();
      }
      return Error::kOk;
    }
    default:
      return Error::kUnsupported;
  }
}

// start_trajectory (apart from exec_command: its cost on its own in the PIL profile)
__attribute__((noinline)) Error Device::cmd_start(const uint8_t* p, uint8_t n, uint32_t now_us, uint16_t& detail) {
  proto::StartTrajectory m;
  if (!proto::decode(p, n, m)) return Error::kBadField;
  if (m.controller > static_cast<uint8_t>(proto::Controller::kPid)) {
    detail = m.controller;
    return Error::kBadField;
  }
  if (state_ == State::kFault) {
    detail = faults_;
    return Error::kFaultLatched;
  }
  if (state_ != State::kArmed) return Error::kBadState;
  if (t_count_ == 0) return Error::kBadState;
  const ControllerKind k = static_cast<ControllerKind>(m.controller);
  const bool sgn_now = kind_ == ControllerKind::SmcSgn, sgn_new = k == ControllerKind::SmcSgn;
  if (sgn_now != sgn_new) {  // apply_paper(values_, sgn_new, p_), as computed when values_ changed
    const PaperSet& c = paper_[sgn_new ? 1 : 0];
    if (!c.ok) return Error::kOutOfRange;
    p_.sp_p1.raw = c.p1;
    p_.sp_p2.raw = c.p2;
    p_.sp_a.raw = c.a;
    p_.sp_b.raw = c.b;
  }
  kind_ = k;
  ctl_.set_kind(k);
  if (!later(last_feedback_us_, now_us - feedback_us_)) last_feedback_us_ = now_us;
  state_ = State::kRunning;
  return Error::kOk;
}

Error Device::cmd_set_param(const uint8_t* p, uint8_t n, uint16_t& detail) {
  proto::SetParam m;
  if (!proto::decode(p, n, m)) return Error::kBadField;
  detail = m.param_id;
  proto::ParamInfo info;
  const int8_t i = param_index(m.param_id);
  if (i < 0 || !proto::param_info(m.param_id, info)) return Error::kUnknownParam;
  if (info.readonly) return Error::kReadonlyParam;
  if (m.value < info.min_raw || m.value > info.max_raw) return Error::kOutOfRange;
  if (state_ == State::kRunning) return Error::kBadState;
  int32_t v[proto::kParamCount];
  for (uint8_t k = 0; k < proto::kParamCount; ++k) v[k] = values_[k];
  v[i] = m.value;
  gen::Params tmp = p_;
  // a paper set's parameter: apply_param computes apply_paper(v, set, ...) (the check), the cache's
  // new entry (paper_cache) with it
  PaperSet c{true, 0, 0, 0, 0};
  if (!apply_param(m.param_id, v, tmp, &c)) return Error::kOutOfRange;  // does not fit the firmware's format
  p_ = tmp;
  values_[i] = m.value;
  refresh();
  switch (static_cast<Param>(m.param_id)) {  // the paper sets' cache follows values_
    case Param::kSmcPaperP1:
    case Param::kSmcPaperP2:
    case Param::kSmcPaperP3: paper_[0] = c; break;
    case Param::kSmcSgnP1:
    case Param::kSmcSgnP2:
    case Param::kSmcSgnP3: paper_[1] = c; break;
    default: break;
  }
  return Error::kOk;
}

// From the payload bytes (proto::Targets' layout: t0_us, dt_us, then the points as two angle16
// each), not a decoded copy: a 13-point message in about a quarter of the cycles (it is handled
// between ticks, so its cost delays the next one). The same checks, order and details as
// decoding first.
Error Device::cmd_targets(const uint8_t* p, uint8_t n, uint32_t now_us, uint16_t& detail) {
  constexpr uint8_t kHead = 6, kPoint = proto::Targets::kPointsElemSize;
  static_assert(kPoint == 4 && proto::Targets::kMinSize == kHead + kPoint, "the targets layout");
  if (n < proto::Targets::kMinSize || n > proto::Targets::kMaxSize || (n - kHead) % kPoint != 0) return Error::kBadField;
  const uint32_t t0_us = proto::get_u32(p);
  const uint16_t dt_us = proto::get_u16(p + 4);
  const uint8_t count = static_cast<uint8_t>((n - kHead) / kPoint);
  const uint8_t* const pts = p + kHead;
  if (state_ == State::kFault) {
    detail = faults_;
    return Error::kFaultLatched;
  }
  if (state_ != State::kArmed && state_ != State::kRunning) return Error::kBadState;
  if (count > 1 && dt_us == 0) return Error::kBadField;
  // -lim <= a <= lim for both angles of every point, in 16 bits when the limit is (a limit of 2^15
  // or more passes every angle16, a negative one none). When the points fit the free slots they
  // are stored as they are checked (one pass over the payload): slots past the buffered ones are
  // read by nothing, so an error found later (this check, or the ones after it) leaves no trace.
  const uint16_t free_slots = static_cast<uint16_t>(kTargetCapacity - t_count_);
  static_assert((kTargetCapacity & (kTargetCapacity - 1u)) == 0, "the ring index wraps by a mask");
  TargetPoint* const first = &targets_[(t_head_ + t_count_) & (kTargetCapacity - 1u)];
  TargetPoint* const ring_end = targets_ + kTargetCapacity;
  const uint32_t dt32 = dt_us;
  const bool stored = count <= free_slots;
  const int32_t lim32 = rshr32<14>(p_.angle_max.raw);  // angle16 raw of the limit
  const bool check = lim32 < 32768;
  // passes: lo <= a <= hi; no limit: every angle16 (lo -32768); lim < 0: none (as -1: hi -1, lo 1)
  const int16_t lim = static_cast<int16_t>(!check ? 32767 : lim32 < 0 ? -1 : lim32);
  const int16_t hi = lim, lo = static_cast<int16_t>(!check ? -32768 : -lim);
  if (stored) {
    TargetPoint* t = first;
    uint32_t t_us = t0_us;  // t0 + dt i
    const uint8_t* q = pts;
    for (uint8_t i = 0; i < count; ++i) {
      const int16_t a = static_cast<int16_t>(proto::get_u16(q)), b = static_cast<int16_t>(proto::get_u16(q + 2));
      if (a > hi || a < lo || b > hi || b < lo) {
        detail = i;
        return Error::kOutOfRange;
      }
      t->t_us = t_us;
      t->a[0] = a;
      t->a[1] = b;
      q += kPoint;
      t_us += dt32;
      if (++t == ring_end) t = targets_;
    }
  } else if (check) {
    const uint8_t* q = pts;
    for (uint8_t i = 0; i < count; ++i, q += kPoint) {
      const int16_t a = static_cast<int16_t>(proto::get_u16(q)), b = static_cast<int16_t>(proto::get_u16(q + 2));
      if (a > lim || a < -lim || b > lim || b < -lim) {
        detail = i;
        return Error::kOutOfRange;
      }
    }
  }
  if (t_count_ > 0) {
    const TargetPoint& last = targets_[(t_head_ + t_count_ - 1u) % kTargetCapacity];
    if (!later(t0_us, last.t_us)) {
      detail = 0;
      return Error::kBadField;  // not after the buffered ones
    }
  }
  const uint32_t t_last = t0_us + dt32 * (count - 1u);
  if (later(now_us, t_last)) {
    detail = static_cast<uint16_t>(count - 1u);
    return Error::kTargetLate;
  }
  if (!stored) {
    detail = free_slots;
    return Error::kBufferFull;
  }
  t_count_ = static_cast<uint16_t>(t_count_ + count);
  // The current segment's e2 arrived: it is computed again with it (reference_new), not carried.
  if (t_count_ >= 3 && !seg_[cur_].has_next) seg_[cur_].live = false;
  bg_pending_ = true;
  return Error::kOk;
}

namespace {
__attribute__((always_inline)) inline uint32_t feedback_capture(const uint8_t* p) {
#if defined(__AVR__)
  uint32_t capture;
  memcpy(&capture, p, 4);  // little endian, as get_u32 (its call: ~20 cycles)
  return capture;
#else
  return proto::get_u32(p);
#endif
}
// angle_from16 (angle16_q28): the 16 bits at bits 16..31, then >> 2, unrolled
__attribute__((always_inline)) inline int32_t feedback_angle(const uint8_t* p) {
  return sar_bits<2>(static_cast<int32_t>(static_cast<uint32_t>(proto::get_u16(p)) << 16));
}
}  // namespace

// The checks of proto::decode(Feedback) and then the gates, in the same order, on the payload
// bytes themselves (no Feedback struct, no frame on the stack); the sample written into
// in_.camera directly (not through cam_, a reference the compiler reloads). Each field is read
// from p where it is used (again for the sample) and nothing is called (flatten: sat_sub32 and
// abs32 inline), so few values live across the function and it needs few saved registers.
__attribute__((flatten)) void Device::on_feedback(const uint8_t* p, uint8_t n, uint32_t now_us) {
  static_assert(proto::Feedback::kMinSize == 9 && proto::Feedback::kMaxSize == 9, "the offsets below");
  if (n != proto::Feedback::kMaxSize) return;
  if (static_cast<int32_t>(static_cast<uint32_t>(p[8]) << 16) < min_quality255_) return;  // quality
  // now_us is the board's time of the frame: on the Mega the last tick's (frames are read between
  // ticks), so a capture up to a period or two after it is no error and keeps its time (the
  // controller takes a sample newer than its tick as of the tick). Further ahead: the host's clock
  // offset is wrong.
  const int32_t age = static_cast<int32_t>(now_us - feedback_capture(p));
  if (age < -2000) return;
  if (age > 0 && static_cast<uint32_t>(age) > max_age_us_) return;
  if (state_ == State::kArmed || state_ == State::kRunning) {
    if (abs32(sat_sub32(feedback_angle(p + 4), out_.theta[0].raw)) > max_jump_) return;
    if (abs32(sat_sub32(feedback_angle(p + 6), out_.theta[1].raw)) > max_jump_) return;
  }
  CameraSample& c = in_.camera;
  c.valid = 1;
  c.capture_us = feedback_capture(p);
  c.angle[0] = Angle{feedback_angle(p + 4)};
  c.angle[1] = Angle{feedback_angle(p + 6)};
  last_feedback_us_ = now_us;
}

// ---- state machine ---------------------------------------------------------------------------------
void Device::enter_armed(bool reset_controller) {
  if (reset_controller) ctl_.reset();
  for (int a = 0; a < kAxes; ++a) {
    hold_pos_[a] = Angle{0};
    hold_ref(last_ref_[a], hold_pos_[a]);
  }
  seg_[cur_].t0 = 0;  // the next tick computes its segment (the coefficients are kept, as ever)
  seg_[cur_].has_next = false;
  clear_targets();
  drivers_ = true;
  last_frame_us_ = now_us_;
  state_ = State::kArmed;
}

void Device::enter_idle() {
  clear_targets();
  state_ = State::kIdle;  // tick(): relax to the rest position, then disable the drivers
  relax_disable_ = true;
}

void Device::note_tick_overrun() {
  if (state_ == State::kArmed || state_ == State::kRunning) latch(Fault::kTickOverrun, 255, 0, now_us_);
}

void Device::latch(Fault f, uint8_t index, int32_t value_q16, uint32_t now_us) {
  const uint16_t bit = proto::mask_of(f);
  const bool is_new = (faults_ & bit) == 0;
  faults_ = static_cast<uint16_t>(faults_ | bit);
  if (bit & kStateFaultMask) {
    if (state_ != State::kFault) {
      state_ = State::kFault;
      fault_t_us_ = now_us;
      hold_phase_ = f != Fault::kEstop;
      relax_disable_ = f == Fault::kEstop;
      clear_targets();
    } else if (f == Fault::kEstop) {
      hold_phase_ = false;
      relax_disable_ = true;
    }
  }
  if (is_new) {
    proto::FaultReport r;
    r.t_us = now_us;
    r.fault = static_cast<uint8_t>(f);
    r.latched = faults_;
    r.state = static_cast<uint8_t>(state_);
    r.index = index;
    r.value = value_q16;
    send(r, true);
  }
}

bool Device::fault_cause_persists(uint16_t bits) const {
  if (bits & proto::mask_of(Fault::kAngleLimit)) {
    for (int a = 0; a < kAxes; ++a)
      if (fabs_fx(out_.theta[a]) > p_.angle_max) return true;
  }
  return false;
}

// The coefficients of the segment starting at targets_[head] (and the fraction's tick step), as
// the reference has always been defined: s01 = div_round(d01 2^10 10^6, T) and, through a parabola
// over e0, e1, e2, acc = div_round(2 10^6 (s12 - s01), 16 (T + T2)) and dv = div_round(2 T (s12 -
// s01), T + T2). Evenly spaced points (T = T2 <= 65535 us, every point of one targets message):
// acc = div_round(62500 (s12 - s01), T) and dv = s12 - s01, exactly, in 32 bits; otherwise (a
// message boundary with another spacing) the 64-bit divisions.
void Device::tick(uint32_t now_us, bool behind) {
  flush_telemetry();  // normally done long before, by the board draining the ring
  const uint32_t elapsed = now_us - now_us_;
  now_us_ = now_us;
  if (!have_time_) {
    have_time_ = true;
    last_frame_us_ = now_us;
    last_feedback_us_ = now_us;
  }
  if ((state_ == State::kArmed || state_ == State::kRunning) && !watchdogs_ok(now_us)) check_watchdogs(now_us);
  if (state_ == State::kArmed || state_ == State::kRunning) {
    in_.now_us = now_us;
    if (state_ == State::kRunning) {
      reference_at(now_us, elapsed);
    } else {
      hold_ref(in_.ref[0], hold_pos_[0]);
      hold_ref(in_.ref[1], hold_pos_[1]);
      seg_[cur_].live = false;  // (in_.ref is no segment's now)
    }
    if (state_ != State::kFault) {
      ctl_.tick(in_, out_);  // in_.camera: the sample on_feedback left, if valid
      in_.camera.valid = 0;  // (cam_)
      if (output_ok()) {
        for (uint8_t m = 0; m < kMotors; ++m) steps_[m] = out_.steps[m];
      } else {
        check_output(now_us);
      }
    }
  } else {
    tick_fault(now_us);
  }
  if (state_ != State::kIdle) {
    if (++tick_count_ >= divider_) {
      tick_count_ = 0;
      if (behind) {
        ++tx_dropped_;
      } else {
        queue_telemetry(now_us);
      }
    }
  } else {
    tick_count_ = 0;
  }
}

// The watchdogs' faults (watchdogs_ok failed), out of line: the usual tick makes no call.
__attribute__((noinline)) void Device::check_watchdogs(uint32_t now_us) {
  const uint32_t since_frame = now_us - last_frame_us_;
  if (since_frame > host_us_) {
    latch(Fault::kHostWatchdog, 255, us_to_q16s(since_frame), now_us);
  } else if (state_ == State::kRunning) {
    const uint32_t since_fb = now_us - last_feedback_us_;
    if (since_fb > feedback_us_) latch(Fault::kFeedbackWatchdog, 255, us_to_q16s(since_fb), now_us);
  }
}

// No watchdog due (host frames; while running, camera samples): check_watchdogs has nothing to do.
inline bool Device::watchdogs_ok(uint32_t now_us) const {
  return now_us - last_frame_us_ <= host_us_ && (state_ != State::kRunning || now_us - last_feedback_us_ <= feedback_us_);
}

// Safety checks on what the controller asks for, in the usual case (all pass: true) without the
// faults' bookkeeping: |theta| <= angle_max (as raw integers: theta <= max and theta >= -max),
// tensions <= act_tmax, step changes within the speed limit (+2 steps of slack).
__attribute__((always_inline)) inline bool Device::output_ok() const {
  const int32_t amax = p_.angle_max.raw;
  for (uint8_t a = 0; a < kAxes; ++a) {
    const int32_t th = out_.theta[a].raw;
    if (th > amax || th < -amax) return false;
  }
  return motors_ok(out_.tension, out_.steps, steps_, p_.act_tmax.raw, rshr32<16>(p_.act_vmax.raw) + 2);
}

// The safety checks (output_ok) with their faults, in their order; the step targets when no
// fault latched.
void Device::check_output(uint32_t now_us) {
  for (int a = 0; a < kAxes; ++a) {
    if (fabs_fx(out_.theta[a]) > p_.angle_max) {
      latch(Fault::kAngleLimit, static_cast<uint8_t>(a), rshr32<12>(out_.theta[a].raw), now_us);
      break;
    }
  }
  const int32_t vmax = rshr32<16>(p_.act_vmax.raw) + 2;
  for (int m = 0; m < kMotors && state_ != State::kFault; ++m) {
    if (out_.tension[m] > p_.act_tmax) latch(Fault::kTensionLimit, static_cast<uint8_t>(m), rshr32<8>(out_.tension[m].raw), now_us);
    const int32_t dv = out_.steps[m] - steps_[m];
    if (dv > vmax || dv < -vmax) latch(Fault::kSpeedLimit, static_cast<uint8_t>(m), dv * 65536, now_us);
  }
  if (state_ != State::kFault) {
    for (int m = 0; m < kMotors; ++m) steps_[m] = out_.steps[m];
  }
}

// fault and idle: hold (fault, watchdog.hold_ms), then move back to the rest position
// (pretension) at the speed limit; then disable the drivers (idle, estop).
void Device::tick_fault(uint32_t now_us) {
  if (state_ == State::kFault && hold_phase_) {
    if (now_us - fault_t_us_ < hold_us_) return;
    hold_phase_ = false;
  }
  int32_t v = rshr32<16>(p_.act_vmax.raw);
  if (v < 1) v = 1;
  for (int m = 0; m < kMotors; ++m) {
    if (steps_[m] > v) steps_[m] -= v;
    else if (steps_[m] < -v) steps_[m] += v;
    else steps_[m] = 0;
  }
  if (relaxed(steps_) && (state_ == State::kIdle || relax_disable_)) drivers_ = false;
  for (int m = 0; m < kMotors; ++m) out_.tension[m] = p_.act_pre;  // the target of the relax
}

// The telemetry frame: COBS adds a code byte and the delimiter to id, seq, payload and CRC
// (one block), so its length is fixed and its place in the ring can be reserved in the tick.
constexpr uint8_t kTelemetryWire = static_cast<uint8_t>(proto::Telemetry::kMaxSize + 6);
static_assert(proto::Telemetry::kMinSize == proto::Telemetry::kMaxSize, "fixed-size telemetry");
static_assert(kTelemetryWire <= proto::kMaxWire, "telemetry fits a frame");

// In the tick: only the ring check (as send_frame does), the seq, and the few fields that a
// command or a latched fault can change before the frame is encoded; out_, steps_ and
// last_ref_ change only in tick(), init() and command handlers, which flush first.
void Device::queue_telemetry(uint32_t now_us) {
  const uint16_t free_bytes = static_cast<uint16_t>(kTxRingSize - tx_pending());
  if (free_bytes < static_cast<uint16_t>(kTelemetryWire + proto::kMaxWire)) {  // a stream leaves room for a reply
    ++tx_dropped_;
    return;
  }
  tel_pending_ = true;
  tel_seq_ = tx_seq_++;
  tel_pos_ = tx_head_;
  tx_head_ = static_cast<uint16_t>(tx_head_ + kTelemetryWire);
  tel_t_us_ = now_us;
  tel_faults_ = faults_;
  tel_state_ = state_;
  tel_targets_ = t_count_;
}

namespace {
// The telemetry frame, field by field as proto::encode(const Telemetry&) (protocol_gen.h) lays
// the payload out; the protocol tests decode these frames. TelSrc: where the fields are.
struct TelSrc {
  const int32_t* ref;    // &last_ref_[0].pos.raw (axis 1's: kRefStride bytes on)
  const TickOutput* o;
  const int32_t* steps;  // kMotors
  uint32_t t_us;
  uint16_t faults;
  uint16_t targets;
  uint8_t state;
  uint8_t seq;
};
constexpr uint8_t kRefStride = sizeof(AxisRef);

// The portable path (every build but the AVR's, and the AVR's reference in the tests): the
// payload in a buffer, then encode_frame.
__attribute__((unused)) uint8_t tel_frame_c(const TelSrc& s, uint8_t* out) {
  uint8_t b[proto::Telemetry::kMaxSize];
  uint8_t* q = b;
  const auto put16 = [&q](int16_t v) {
    proto::put_u16(q, static_cast<uint16_t>(v));
    q += 2;
  };
  proto::put_u32(q, s.t_us);
  q += 4;
  put16(sat16_rshr<14>(s.ref[0]));  // reference: angle16
  put16(sat16_rshr<14>(*reinterpret_cast<const int32_t*>(reinterpret_cast<const uint8_t*>(s.ref) + kRefStride)));
  for (int a = 0; a < kAxes; ++a) put16(sat16_rshr<14>(s.o->theta[a].raw));  // estimate
  for (int a = 0; a < kAxes; ++a) put16(sat16_rshr<14>(s.o->omega[a].raw));  // rate
  for (int a = 0; a < kAxes; ++a) put16(sat16_rshr<11>(s.o->sigma[a].raw));  // sigma16
  const bool fault = s.state == static_cast<uint8_t>(State::kFault);            // control: force16, 0 in a fault
  for (int a = 0; a < kAxes; ++a) put16(fault ? 0 : sat16_rshr<14>(s.o->force[a].raw));
  for (int m = 0; m < kMotors; ++m) put16(sat16_rshr<14>(s.o->tension[m].raw));  // tension: force16
  for (int m = 0; m < kMotors; ++m, q += 4) proto::put_u32(q, static_cast<uint32_t>(s.steps[m]));
  proto::put_u16(q, s.faults);
  q[2] = s.state;
  proto::put_u16(q + 3, s.targets);
  return encode_frame(proto::Telemetry::kId, s.seq, b, proto::Telemetry::kMaxSize, out);
}

#if defined(__AVR__)
// The AVR's: no payload buffer, every byte straight through the CRC and COBS as it is made.
// WRIST_TEL_PUT(R): byte R (a register) into the CRC (crc = (crc << 8) ^ T[(crc >> 8) ^ R]) and
// out at X; a zero closes the open code (start[-1] = X - start, start = X). 16 cycles (a zero 21).
#define WRIST_TEL_PUT(R)             \
  "mov r30, " R "\n\t"               \
  "eor r30, %[hi]\n\t"               \
  "ldi r31, hi8(%[tab])\n\t"         \
  "lpm %[hi], Z\n\t"                 \
  "eor %[hi], %[lo]\n\t"             \
  "inc r31\n\t"                      \
  "lpm %[lo], Z\n\t"                 \
  "st %a[p]+, " R "\n\t"             \
  "tst " R "\n\t"                    \
  "brne 1f\n\t"                      \
  "movw r30, %A[s]\n\t"              \
  "movw %A[s], %A[p]\n\t"            \
  "mov __tmp_reg__, %A[p]\n\t"       \
  "sub __tmp_reg__, r30\n\t"         \
  "st -Z, __tmp_reg__\n"             \
  "1:\n\t"
// WRIST_TEL16_14(OFF) / _11: sat16_rshr<14 or 11> of the int32 at Y + OFF, then its two bytes
// put (low first). Bytes 1..3 only (byte 0 cannot change round(v / 2^S) for S >= 9); u = v +
// 2^(S-1), which fits 16 bits after the shift iff bits S+15..31 of u are all equal (else
// saturate by the sign of u; an overflow of the addition: v near INT32_MAX, high). 18 cycles
// (saturated: 14) and the two puts.
#define WRIST_TEL16_HEAD(OFF, NM, MASK)      \
  "ldd %[b1], %a[y]+" #OFF "+1\n\t"          \
  "ldd %[b2], %a[y]+" #OFF "+2\n\t"          \
  "ldd %[b3], %a[y]+" #OFF "+3\n\t"          \
  "subi %[b1], " #NM "\n\t"                  \
  "sbci %[b2], 0xFF\n\t"                     \
  "sbci %[b3], 0xFF\n\t"                     \
  "brvs 6f\n\t"                              \
  "mov %[t], %[b3]\n\t"                      \
  "subi %[t], " #NM "\n\t"                   \
  "andi %[t], " #MASK "\n\t"                 \
  "brne 5f\n\t"
#define WRIST_TEL16_SAT(L, H)                \
  "rjmp 7f\n"                                \
  "5:\tsbrc %[b3], 7\n\t"                    \
  "rjmp 8f\n"                                \
  "6:\tldi " L ", 0xFF\n\t"                  \
  "ldi " H ", 0x7F\n\t"                      \
  "rjmp 7f\n"                                \
  "8:\tldi " L ", 0x00\n\t"                  \
  "ldi " H ", 0x80\n"                        \
  "7:\n\t" WRIST_TEL_PUT(L) WRIST_TEL_PUT(H)
// S = 14: kM = 2^(14-9) = 0x20, -kM = 0xE0, mask ~(2 kM - 1) = 0xC0; u >> 14 = bytes 1..3 << 2, bytes 2..3
#define WRIST_TEL16_14(OFF)                                                       \
  WRIST_TEL16_HEAD(OFF, 0xE0, 0xC0)                                               \
  "lsl %[b1]\n\trol %[b2]\n\trol %[b3]\n\tlsl %[b1]\n\trol %[b2]\n\trol %[b3]\n\t" \
  WRIST_TEL16_SAT("%[b2]", "%[b3]")
// S = 11: kM = 4, -kM = 0xFC, mask 0xF8; u >> 11 = bytes 1..3 >> 3, bytes 1..2
#define WRIST_TEL16_11(OFF)                                                         \
  WRIST_TEL16_HEAD(OFF, 0xFC, 0xF8)                                                 \
  "asr %[b3]\n\tror %[b2]\n\tror %[b1]\n\tasr %[b3]\n\tror %[b2]\n\tror %[b1]\n\t"   \
  "asr %[b3]\n\tror %[b2]\n\tror %[b1]\n\t"                                         \
  WRIST_TEL16_SAT("%[b1]", "%[b2]")
#define WRIST_TEL_OPS [hi] "+r"(hi), [lo] "+r"(lo), [p] "+x"(p), [s] "+r"(start)
#define WRIST_TEL_FIELD_OPS WRIST_TEL_OPS, [b1] "=&d"(b1), [b2] "=&d"(b2), [b3] "=&d"(b3), [t] "=&d"(t)

static_assert(sizeof(AxisRef) == 12 && offsetof(AxisRef, pos) == 0, "the reference fields at Y + 0, Y + 12");
static_assert(offsetof(TickOutput, force) == 0 && offsetof(TickOutput, sigma) == 8 && offsetof(TickOutput, theta) == 16 &&
                  offsetof(TickOutput, omega) == 24 && offsetof(TickOutput, tension) == 32,
              "the output fields at Y + the offsets below");

// About 1,450 cycles a frame with its call (the C path: about 3,100).
__attribute__((noinline)) uint8_t tel_frame_avr(const TelSrc& src, uint8_t* out) {
  uint8_t* p = out + 1;
  uint8_t* start = p;
  uint8_t hi = 0xFF, lo = 0xFF, b1, b2, b3, t;
  {
    const uint8_t id = proto::Telemetry::kId, seq = src.seq;
    const uint32_t tu = src.t_us;
    __asm__ volatile(WRIST_TEL_PUT("%[id]") WRIST_TEL_PUT("%[seq]") WRIST_TEL_PUT("%A[tu]") WRIST_TEL_PUT("%B[tu]")
                         WRIST_TEL_PUT("%C[tu]") WRIST_TEL_PUT("%D[tu]")
                     : WRIST_TEL_OPS
                     : [id] "r"(id), [seq] "r"(seq), [tu] "r"(tu), [tab] "i"(&kCrcTables)
                     : "r30", "r31", "memory");
  }
  __asm__ volatile(WRIST_TEL16_14(0) WRIST_TEL16_14(12)  // reference: angle16
                   : WRIST_TEL_FIELD_OPS
                   : [y] "b"(src.ref), [tab] "i"(&kCrcTables)
                   : "r30", "r31", "memory");
  const TickOutput* o = src.o;
  __asm__ volatile(WRIST_TEL16_14(16) WRIST_TEL16_14(20)    // estimate: angle16
                       WRIST_TEL16_14(24) WRIST_TEL16_14(28)  // rate: rate16
                           WRIST_TEL16_11(8) WRIST_TEL16_11(12)  // sigma16
                   : WRIST_TEL_FIELD_OPS
                   : [y] "b"(o), [tab] "i"(&kCrcTables)
                   : "r30", "r31", "memory");
  if (src.state == static_cast<uint8_t>(State::kFault)) {  // control: 0 in a fault
    __asm__ volatile(WRIST_TEL_PUT("__zero_reg__") WRIST_TEL_PUT("__zero_reg__") WRIST_TEL_PUT("__zero_reg__")
                         WRIST_TEL_PUT("__zero_reg__")
                     : WRIST_TEL_OPS
                     : [tab] "i"(&kCrcTables)
                     : "r30", "r31", "memory");
  } else {
    __asm__ volatile(WRIST_TEL16_14(0) WRIST_TEL16_14(4)  // control: force16
                     : WRIST_TEL_FIELD_OPS
                     : [y] "b"(o), [tab] "i"(&kCrcTables)
                     : "r30", "r31", "memory");
  }
  __asm__ volatile(WRIST_TEL16_14(32) WRIST_TEL16_14(36) WRIST_TEL16_14(40) WRIST_TEL16_14(44)  // tension: force16
                   : WRIST_TEL_FIELD_OPS
                   : [y] "b"(o), [tab] "i"(&kCrcTables)
                   : "r30", "r31", "memory");
  // motor_steps: 16 bytes as they are (little endian), two at a time
  __asm__ volatile(
      "ldd %[b1], %a[y]+0\n\tldd %[b2], %a[y]+1\n\t" WRIST_TEL_PUT("%[b1]") WRIST_TEL_PUT("%[b2]")
      "ldd %[b1], %a[y]+2\n\tldd %[b2], %a[y]+3\n\t" WRIST_TEL_PUT("%[b1]") WRIST_TEL_PUT("%[b2]")
      "ldd %[b1], %a[y]+4\n\tldd %[b2], %a[y]+5\n\t" WRIST_TEL_PUT("%[b1]") WRIST_TEL_PUT("%[b2]")
      "ldd %[b1], %a[y]+6\n\tldd %[b2], %a[y]+7\n\t" WRIST_TEL_PUT("%[b1]") WRIST_TEL_PUT("%[b2]")
      "ldd %[b1], %a[y]+8\n\tldd %[b2], %a[y]+9\n\t" WRIST_TEL_PUT("%[b1]") WRIST_TEL_PUT("%[b2]")
      "ldd %[b1], %a[y]+10\n\tldd %[b2], %a[y]+11\n\t" WRIST_TEL_PUT("%[b1]") WRIST_TEL_PUT("%[b2]")
      "ldd %[b1], %a[y]+12\n\tldd %[b2], %a[y]+13\n\t" WRIST_TEL_PUT("%[b1]") WRIST_TEL_PUT("%[b2]")
      "ldd %[b1], %a[y]+14\n\tldd %[b2], %a[y]+15\n\t" WRIST_TEL_PUT("%[b1]") WRIST_TEL_PUT("%[b2]")
      : WRIST_TEL_FIELD_OPS
      : [y] "b"(src.steps), [tab] "i"(&kCrcTables)
      : "r30", "r31", "memory");
  {
    const uint16_t f = src.faults, n = src.targets;
    const uint8_t st = src.state;
    __asm__ volatile(WRIST_TEL_PUT("%A[f]") WRIST_TEL_PUT("%B[f]") WRIST_TEL_PUT("%[st]") WRIST_TEL_PUT("%A[n]")
                         WRIST_TEL_PUT("%B[n]")
                     : WRIST_TEL_OPS
                     : [f] "r"(f), [st] "r"(st), [n] "r"(n), [tab] "i"(&kCrcTables)
                     : "r30", "r31", "memory");
  }
  (void)b1, (void)b2, (void)b3, (void)t;
  // the CRC (little endian), COBS only; the last code byte; the delimiter
  const uint8_t crc[2] = {lo, hi};
  for (uint8_t i = 0; i < 2; ++i) {
    const uint8_t b = crc[i];
    *p++ = b;
    if (b == 0) {
      start[-1] = static_cast<uint8_t>(p - start);
      start = p;
    }
  }
  start[-1] = static_cast<uint8_t>(p - start + 1);
  *p++ = 0;
  return static_cast<uint8_t>(p - out);
}
#undef WRIST_TEL_PUT
#undef WRIST_TEL16_HEAD
#undef WRIST_TEL16_SAT
#undef WRIST_TEL16_14
#undef WRIST_TEL16_11
#undef WRIST_TEL_OPS
#undef WRIST_TEL_FIELD_OPS
#endif
}  // namespace

__attribute__((noinline)) uint8_t Device::emit_telemetry(uint8_t* out) const {
  static_assert(kAxes == 2 && kMotors == 4, "the fields");
  const TelSrc s{&last_ref_[0].pos.raw, &out_, steps_, tel_t_us_, tel_faults_, tel_targets_,
                 static_cast<uint8_t>(tel_state_), tel_seq_};
#if defined(__AVR__)
  return tel_frame_avr(s, out);
#else
  return tel_frame_c(s, out);
#endif
}

void Device::encode_telemetry() {
  tel_pending_ = false;
  const uint16_t at = static_cast<uint16_t>(tel_pos_ & (kTxRingSize - 1));
  if (at + kTelemetryWire <= kTxRingSize) {  // contiguous in the ring: encode in place
    emit_telemetry(&tx_[at]);
    return;
  }
  encode_telemetry_wrapped(at);
}

// Across the ring's end: through a buffer (apart, so that the usual case needs no stack frame).
__attribute__((noinline)) void Device::encode_telemetry_wrapped(uint16_t at) {
  uint8_t buf[proto::kMaxWire];
  const uint8_t n = emit_telemetry(buf);
  (void)n;  // == kTelemetryWire (one COBS block)
  const uint8_t first = static_cast<uint8_t>(kTxRingSize - at);
  memcpy(&tx_[at], buf, first);
  memcpy(tx_, buf + first, static_cast<size_t>(kTelemetryWire - first));
}

// ---- transmit ring --------------------------------------------------------------------------------
bool Device::send_frame(uint8_t id, const uint8_t* payload, uint8_t len, bool stream) {
  // The usual case: room for any frame (kMaxWire), contiguous at the head: encoded in place (no
  // copy). The bytes past the head are no one's (the reader stops at tx_ready_end() <= head).
  const uint16_t head = tx_head_;
  const uint16_t at = static_cast<uint16_t>(head & (kTxRingSize - 1));
  const uint16_t free_bytes = static_cast<uint16_t>(kTxRingSize - tx_pending());
  if (at + proto::kMaxWire <= kTxRingSize && free_bytes >= (stream ? 2u : 1u) * proto::kMaxWire) {
    const uint8_t n = encode_frame(id, tx_seq_, payload, len, &tx_[at]);
    if (n == 0) return false;
    ++tx_seq_;
    tx_head_ = static_cast<uint16_t>(head + n);
    return true;
  }
  return send_frame_wrapped(id, payload, len, stream);
}

// Near the ring's end or when it is nearly full: through a buffer (apart, so that the usual case
// needs no stack frame).
__attribute__((noinline)) bool Device::send_frame_wrapped(uint8_t id, const uint8_t* payload, uint8_t len, bool stream) {
  uint8_t buf[proto::kMaxWire];
  const uint8_t n = encode_frame(id, tx_seq_, payload, len, buf);
  if (n == 0) return false;
  const uint16_t free_bytes = static_cast<uint16_t>(kTxRingSize - tx_pending());
  const uint16_t need = static_cast<uint16_t>(n + (stream ? proto::kMaxWire : 0));  // streams leave room for a reply
  if (free_bytes < need) {
    ++tx_dropped_;
    return false;
  }
  ++tx_seq_;
  // At most two pieces (memcpy: the byte loop reloaded and stored tx_head_ every byte, its
  // uint8_t stores may alias it).
  const uint16_t head = tx_head_;
  const uint16_t at = static_cast<uint16_t>(head & (kTxRingSize - 1));
  const uint16_t first = n < static_cast<uint16_t>(kTxRingSize - at) ? n : static_cast<uint16_t>(kTxRingSize - at);
  memcpy(&tx_[at], buf, first);
  memcpy(tx_, buf + first, static_cast<size_t>(n - first));
  tx_head_ = static_cast<uint16_t>(head + n);
  return true;
}

uint8_t Device::tx_pop() {
  flush_telemetry();
  if (tx_head_ == tx_tail_) return 0;
  const uint8_t b = tx_[tx_tail_ & (kTxRingSize - 1)];
  ++tx_tail_;
  return b;
}

uint16_t Device::tx_read(uint8_t* dst, uint16_t max) {
  flush_telemetry();
  uint16_t n = tx_pending();
  if (n > max) n = max;
  // At most two pieces: up to the end of the ring, then from its start (memcpy, not tx_pop).
  const uint16_t at = static_cast<uint16_t>(tx_tail_ & (kTxRingSize - 1));
  const uint16_t first = n < static_cast<uint16_t>(kTxRingSize - at) ? n : static_cast<uint16_t>(kTxRingSize - at);
  memcpy(dst, &tx_[at], first);
  memcpy(dst + first, tx_, static_cast<size_t>(n - first));
  tx_tail_ = static_cast<uint16_t>(tx_tail_ + n);
  return n;
}

}  // namespace wrist
