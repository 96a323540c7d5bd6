// wrist::Device: the firmware's command layer and safety state machine.
//
// It sits between the board layer (bytes, a 1 kHz tick, step targets, driver enables) and
// the per-tick controller (controller.h). Portable C++14: no heap, STL, float or exceptions.
//
// Board-layer API (firmware/avr/main.cpp, firmware/native/native_device.cpp):
//
//   static wrist::Device dev;                    // one instance, static storage
//   dev.init(board);                             // once, before the first tick (loads params)
//   main loop:  while (uart_read(&b)) dev.rx_byte(b, micros_now);  (or dev.rx_bytes(buf, n, micros_now))
//               if (dev.background_pending()) dev.background();   // when no tick is due
//               while (dev.tx_pending()) { if (!uart_tx_free()) break; uart_write(dev.tx_pop()); }
//               (or in bulk: n = dev.tx_read(dst, room); or in place: tx_ring, tx_ready_end, tx_sent_to)
//   every 1 ms: dev.tick(now_us); then give dev.steps()[m] to the step planner of motor m
//               and dev.drivers_enabled() to the ENABLE pins.
//   on a UART overrun / lost byte: dev.note_rx_overrun(n); on a late tick: dev.note_tick_overrun().
//
// State machine (proto::State):
//   idle    drivers off. -> armed (arm), -> fault (estop)
//   armed   drivers on, controller holding a constant reference (0 after arm, the last
//           reference after stop); targets may be buffered. -> running (start_trajectory),
//           -> idle (disarm), -> fault (any fault, estop)
//   running controller following the target buffer. -> armed (stop), -> idle (disarm), -> fault
//   fault   latched faults; motors first hold (watchdog.hold_ms, not for estop), then move back
//           to their armed position (the pretensioned rest) at the speed limit; after an estop
//           the drivers are then disabled. -> idle (clear_fault of every latched fault whose
//           cause is gone).
// Faults (proto::Fault), latched until clear_fault: feedback_watchdog (running, no accepted
// camera sample for watchdog.feedback_ms), host_watchdog (armed/running, no valid frame for
// watchdog.host_ms), angle_limit (|estimate| > limit.angle_max), tension_limit, speed_limit
// (defensive: the actuation clips both, so these mean an internal error), target_underrun
// (running past the last buffered target for watchdog.target_underrun_ms), estop,
// tick_overrun (reported by the board). params_default is a warning bit: it latches when the
// stored parameter block is bad (defaults in use) but does not change the state.
//
// Duplicates: the (seq, crc) of the last acknowledged command and its reply are kept; the
// same (seq, crc) again is answered with the same reply and nothing is applied. hello clears it.
#ifndef WRIST_DEVICE_H
#define WRIST_DEVICE_H

#include <stdint.h>

#include "controller.h"
#include "frame.h"
#include "params_store.h"
#include "protocol_gen.h"

namespace wrist {

constexpr uint16_t kTargetCapacity = 64;  // points (at 10 ms spacing: 640 ms ahead)
constexpr uint16_t kTxRingSize = 256;     // bytes; 256: tx_ready_end / tx_sent_to take 8-bit indices
constexpr uint8_t kFwMajor = 0;
constexpr uint8_t kFwMinor = 4;
constexpr uint8_t kFwPatch = 0;

struct DeviceBoard {
  ParamStorage storage;  // EEPROM or a byte array; storage.read == nullptr: none
  uint32_t mcu_clock_hz = 16000000u;
  uint8_t board = 0;     // proto::Board
  uint32_t build_id = 0;
  uint8_t build_flags = 0;
  // The controller's parameter block and tables; nullptr: the generated defaults. Must outlive
  // the device (the block is copied, the tables are not).
  const gen::Params* params = nullptr;
  const Tables* tables = nullptr;
  // WristConfig.hash32 of the config params and tables come from (hello, the EEPROM block):
  // the generated one's, or a twin's own config (firmware/native).
  uint32_t config_hash = gen::kConfigHash32;
  // Ticks from a tick's step targets to the tick in which the motors move to them, beyond the
  // next one (Controller::set_actuation_delay): 0 natively, board::kPlanAhead on the AVR.
  uint8_t actuation_delay = 0;
};

struct TargetPoint {
  uint32_t t_us;
  int16_t a[kAxes];  // angle16
};

// One tick's step of one axis of the running reference (Device::Segment): pos (Q28) and vel
// (Q24) by whole units, vel's fraction by vel_r / 4096.
struct RefStep {
  int32_t pos, vel;
  uint16_t vel_r;
};

class Device {
 public:
  Device();
  void init(const DeviceBoard& board);

  // One received byte at MCU time now_us.
  void rx_byte(uint8_t byte, uint32_t now_us);
  void rx_bytes(const uint8_t* data, uint8_t n, uint32_t now_us);  // the same, n bytes at once
  void note_rx_overrun(uint16_t lost) { rx_overrun_ += lost; }
  void note_tick_overrun();
  // The 1 kHz tick at MCU time now_us.
  // behind: the board is catching up with its ticks (this one was due before the last ended): a
  // telemetry frame due now is dropped (counted in tx_dropped), the time goes to the camera frames.
  void tick(uint32_t now_us, bool behind = false);
  // Work of the coming ticks done ahead, in the main loop, one step a call (a few thousand
  // cycles, twice per target segment): the coefficients of the next target segment, then its
  // reference at its first tick. Optional: without it the tick computes them itself (same
  // values, slower tick). background_pending(): whether a call has work (cheap, inline: call
  // background() only then, with interrupts enabled, when no tick is due).
  void background();
  bool background_pending() const { return bg_pending_; }

  // Output of the last tick.
  const int32_t* steps() const { return steps_; }
  bool drivers_enabled() const { return drivers_; }
  const TickOutput& last_output() const { return out_; }

  // The transmit ring (the board layer drains it).
  uint16_t tx_pending() const { return static_cast<uint16_t>(tx_head_ - tx_tail_); }
  uint8_t tx_pop();
  uint16_t tx_read(uint8_t* dst, uint16_t max);
  // Or read in place, with no copy (the AVR's UDRE interrupt): the ring itself; tx_ready_end(),
  // the ring index up to which its bytes may be sent (the telemetry flushed first; at most 255
  // on from the tail, so that the reader's 8-bit index never laps); tx_sent_to(at), the reader
  // is at ring index at (between the tail and the last tx_ready_end()): the bytes before it are
  // gone (tx_pending() and the ring's free space count them no more).
  const uint8_t* tx_ring() const { return tx_; }
  uint8_t tx_ready_end() {
    flush_telemetry();
    const uint16_t n = tx_pending();
    return static_cast<uint8_t>(tx_tail_ + (n > 255u ? 255u : n));
  }
  void tx_sent_to(uint8_t at) {
    tx_tail_ = static_cast<uint16_t>(tx_tail_ + static_cast<uint8_t>(at - static_cast<uint8_t>(tx_tail_)));
  }
  // Telemetry is queued by tick() (its place in the ring and its seq reserved there) and
  // encoded here, at the first tx_pop/tx_read/received frame/tick after it: the frame's
  // CRC and COBS never run inside the control tick. Idempotent; the bytes are the same.
  void flush_telemetry() {
    if (tel_pending_) encode_telemetry();
  }

  proto::State state() const { return state_; }
  uint16_t faults() const { return faults_; }
  uint16_t targets_buffered() const { return t_count_; }
  const FrameCounters& frame_counters() const { return rx_.counters(); }
  uint32_t duplicates() const { return duplicates_; }
  uint32_t tx_dropped() const { return tx_dropped_; }
  // Protocol parameter value (raw) by id; false when unknown.
  bool param(uint16_t id, int32_t& raw) const;

 private:
  // dispatch
  void rx_bytes_rest(const uint8_t* data, uint8_t n, uint32_t now_us);
  void dispatch(uint32_t now_us);  // the frame rx_ holds
  void on_frame(uint32_t now_us);
  void reply_ack(uint8_t req_seq, uint8_t req_id);
  void reply_nack(uint8_t req_seq, uint8_t req_id, proto::Error e, uint16_t detail);
  void send_cached();
  proto::Error exec_command(uint8_t id, const uint8_t* p, uint8_t n, uint32_t now_us, uint16_t& detail);
  proto::Error cmd_start(const uint8_t* p, uint8_t n, uint32_t now_us, uint16_t& detail);
  proto::Error cmd_set_param(const uint8_t* p, uint8_t n, uint16_t& detail);
  proto::Error cmd_targets(const uint8_t* p, uint8_t n, uint32_t now_us, uint16_t& detail);
  void on_feedback(const uint8_t* p, uint8_t n, uint32_t now_us);
  // state
  void enter_armed(bool reset_controller);
  void enter_idle();
  void latch(proto::Fault f, uint8_t index, int32_t value_q16, uint32_t now_us);
  bool fault_cause_persists(uint16_t bits) const;
  void reference_at(uint32_t now_us, uint32_t elapsed);
  bool watchdogs_ok(uint32_t now_us) const;
  void check_watchdogs(uint32_t now_us);
  bool output_ok() const;
  void check_output(uint32_t now_us);
  void tick_fault(uint32_t now_us);
  void queue_telemetry(uint32_t now_us);
  void encode_telemetry();
  void encode_telemetry_wrapped(uint16_t at);  // its frame across the ring's end
  uint8_t emit_telemetry(uint8_t* out) const;  // the frame at out (kMaxWire bytes); its length
  // params
  void load_defaults();
  void apply_all();

  int32_t value(proto::Param id) const;
  void refresh();  // the cached device-level parameters below
  // apply_paper's result for the smc-paper (0) and smc-sgn (1) sets of values_ (start_trajectory)
  struct PaperSet {
    bool ok;
    int16_t p1, p2, a, b;
  };
  PaperSet paper_[2];
  void paper_cache(bool sgn);
  static void paper_set(const gen::Params& p, PaperSet& c);
  // paper: a paper set's parameter: that set's apply_paper result (when true)
  bool apply_param(uint16_t id, const int32_t* values, gen::Params& p, PaperSet* paper = nullptr) const;
  void paper_cache_all();
  // tx
  bool send_frame(uint8_t id, const uint8_t* payload, uint8_t len, bool stream);
  bool send_frame_wrapped(uint8_t id, const uint8_t* payload, uint8_t len, bool stream);
  template <class M>
  bool send(const M& m, bool stream) {
    uint8_t payload[proto::kMaxPayload];
    const uint8_t len = encode(m, payload);
    if (len == proto::kEncodeError) return false;
    return send_frame(M::kId, payload, len, stream);
  }

  DeviceBoard board_;
  FrameParser rx_;
  gen::Params p_;
  Tables tables_;
  Controller ctl_;
  ControllerKind kind_;
  int32_t values_[proto::kParamCount];
  uint32_t host_us_, feedback_us_, hold_us_, underrun_us_, max_age_us_;
  int32_t min_quality255_, max_jump_;  // min_quality * 255 (on_feedback)
  uint16_t divider_;

  proto::State state_;
  uint16_t faults_;
  bool drivers_;
  bool relax_disable_;  // after the relax: disable the drivers (estop)
  uint32_t fault_t_us_;
  bool hold_phase_;
  uint32_t now_us_;
  uint16_t tick_count_;
  bool have_time_;

  // watchdogs
  uint32_t last_frame_us_;
  uint32_t last_feedback_us_;

  // The controller's input, kept from tick to tick: running, reference_at carries its
  // reference (in_.ref) and on_feedback writes the camera sample waiting for the next tick
  // (in_.camera) in place. last_ref_ is the reference the controller saw last (it is written
  // only when the controller runs).
  TickInput in_;
  CameraSample& cam_ = in_.camera;

  // target buffer (ring)
  TargetPoint targets_[kTargetCapacity];
  uint16_t t_head_;
  uint16_t t_count_;
  Angle hold_pos_[kAxes];  // armed: the reference held (at rest: vel = 0, ff = 0)
  AxisRef (&last_ref_)[kAxes] = in_.ref;
  // One segment e0 -> e1 of the target buffer, ready for reference_at: what the tick needs
  // beyond the two points (their slopes and the acceleration through e0, e1, e2), and the
  // reference itself, carried from tick to tick. Computed once per segment, normally by
  // background() in the main loop before the segment starts (no division in the tick), else by
  // the tick.
  struct Segment {
    uint32_t t0;              // e0's time: the current segment's key
    uint16_t head;            // e0's slot in the buffer (with has_next: the prepared segment's key)
    bool has_next : 1;        // computed with the point e2 after e1
    bool ready : 1;           // (the prepared slot) holds a computed segment
    bool steps : 1;           // the tick steps are valid: 1 tick < T <= 65535 us, vel cannot saturate
    bool live : 1;            // (current) in_.ref, f_rem, vel_r, ticks: the reference of the last tick
    bool primed : 1;          // (prepared) start_, f_rem, vel_r, ticks: the reference of its first tick
    Rate s01[kAxes];          // slope e0 -> e1 (Q24 rad/s)
    int32_t dv[kAxes];        // velocity change across the segment (Q24)
    Fx<19> ff[kAxes];         // ref_ff of its acceleration: m acc (Q19), the smc law's feedforward
    // The reference carried from tick to tick. At dt (0 <= dt < T) with frac12 = floor((dt << 12)
    // / T) and remainder f_rem, per axis: pos = e0 + d frac12 / 4096 (Q28), vel = s01 +
    // round(dv (frac12 - 2048) / 4096) (Q24), whose fraction is vel_r / 4096 (0 <= vel_r < 4096,
    // exact). One tick later frac12 grows by f_qstep, or by f_qstep + 1 when the remainder wraps:
    // each axis by its step[0] or step[1], additions only.
    uint16_t T;               // e1 - e0, with steps
    uint16_t f_rstep;         // the remainder of f_qstep = floor((kTickUs << 12) / T), with steps
    uint16_t f_rem;
    uint8_t ticks;            // ticks of the segment still to come after this one (before e1)
    uint16_t vel_r[kAxes];
    RefStep step[2][kAxes];
  };
  // The prepared segment's first tick (primed): at start_us_, pos and vel (ff: the segment's).
  Angle start_pos_[kAxes];
  Rate start_vel_[kAxes];
  uint32_t start_us_;
  Segment seg_[2];            // seg_[cur_]: the current segment; the other: the prepared one
  uint8_t cur_;
  bool bg_pending_ = false;   // the buffer or the current segment changed since background() was done
  void compute_segment(Segment& s, uint16_t head, bool has_next) const;
  bool segment_key(uint16_t& head, bool& has_next) const;  // the segment background() prepares
  static bool segment_at(Segment& s, const TargetPoint& e0, const TargetPoint& e1, uint32_t T, uint32_t dt,
                         AxisRef ref[kAxes]);
  static void hold_ref(AxisRef& r, Angle pos);
  void start_ref(AxisRef ref[kAxes], const Segment& p);
  void segment_tick(Segment& s);
  bool segment_start(uint32_t now_us);
  void reference_next(uint32_t now_us, uint32_t elapsed);
  void reference_new(uint32_t now_us);
  void clear_targets();

  TickOutput out_;
  int32_t steps_[kMotors];

  // duplicate filter
  bool dup_valid_;
  uint8_t dup_seq_;
  uint16_t dup_crc_;
  uint8_t dup_reply_id_;  // Ack::kId or Nack::kId
  uint8_t dup_req_id_;
  uint8_t dup_error_;
  uint16_t dup_detail_;

  // counters
  uint32_t duplicates_;
  uint32_t rx_overrun_;
  uint32_t tx_dropped_;

  // tx ring
  uint8_t tx_[kTxRingSize];
  uint16_t tx_head_;
  uint16_t tx_tail_;
  uint8_t tx_seq_;

  // the telemetry frame queued by the last tick (encoded by flush_telemetry)
  bool tel_pending_;
  uint8_t tel_seq_;
  uint16_t tel_pos_;       // its first byte in the ring (tx_head_ when queued)
  uint32_t tel_t_us_;      // what may change between the tick and the encoding
  uint16_t tel_faults_;
  proto::State tel_state_;
  uint16_t tel_targets_;
};

}  // namespace wrist

#endif  // WRIST_DEVICE_H
