// SCOUT MINI base state machine. Protocol facts: AgileX's SCOUT MINI user manual and ugv_sdk; docs/robot-link.md
// (detection rule from the SDK's protocol detector DET: 0x221 or 0x241 means V2, 0x151 means V1, never decide on 0x211;
// mode select 0x421 confirmed by 0x211 byte 1; fault bits of 0x211 byte 4 as the SCOUT 2.0 manual).
#include "msvs/drivers/agilex_base.hpp"

#include <linux/can/error.h>
#include <algorithm>
#include <limits>

namespace msvs::agilex {
namespace {
constexpr std::int64_t kNever = std::numeric_limits<std::int64_t>::max();

// What the motion frame carries after encoding (the clamped, rounded command).
MotionCommand as_sent(const CanFrame& f) {
  auto d = decode(f);
  if (auto* m = std::get_if<Message>(&d)) {
    if (auto* c = std::get_if<MotionCommand>(m)) return *c;
  }
  return {};
}
}  // namespace

const char* to_string(BaseState s) {
  switch (s) {
    case BaseState::kDetecting:
      return "DETECTING";
    case BaseState::kEnabling:
      return "ENABLING";
    case BaseState::kReady:
      return "READY";
    case BaseState::kFault:
      return "FAULT";
    case BaseState::kUnsupported:
      return "UNSUPPORTED";
  }
  return "?";
}

std::string fault_names(std::uint32_t f) {
  static const std::pair<std::uint32_t, const char*> names[] = {{kFaultEstop, "estop"},
                                                                {kFaultBatteryFault, "battery"},
                                                                {kFaultRcLost, "rc_lost"},
                                                                {kFaultRcOverride, "rc_override"},
                                                                {kFaultMotorDriver, "motor_driver"},
                                                                {kFaultSystemException, "system_exception"},
                                                                {kFaultFeedbackStale, "feedback_stale"},
                                                                {kFaultBusOff, "bus_off"},
                                                                {kFaultEnableTimeout, "enable_timeout"}};
  std::string out;
  for (const auto& [bit, name] : names) {
    if ((f & bit) == 0) continue;
    if (!out.empty()) out += ',';
    out += name;
  }
  return out.empty() ? "none" : out;
}

ScoutMiniBase::ScoutMiniBase(const BaseConfig& cfg) : cfg_(cfg) {}

void ScoutMiniBase::start(std::int64_t now_ns) {
  *this = ScoutMiniBase(cfg_);
  enter(BaseState::kDetecting, now_ns);
}

void ScoutMiniBase::enter(BaseState s, std::int64_t now_ns) {
  state_ = s;
  state_since_ = now_ns;
  if (s == BaseState::kEnabling) next_mode_request_ = now_ns;
  if (s != BaseState::kReady) {
    wanted_at_ = -1;        // the caller must command again after any interruption
    next_motion_ = now_ns;  // a zero command goes out at once
  }
  if (s == BaseState::kFault) ++counters_.fault_entries;
}

void ScoutMiniBase::raise(std::uint32_t faults, std::int64_t now_ns) {
  faults_ |= faults;
  if (state_ != BaseState::kFault) enter(BaseState::kFault, now_ns);
}

std::int64_t ScoutMiniBase::stale_deadline(Stream s) const {
  const std::int64_t p = cfg_.stream_period_ns[static_cast<std::size_t>(s)];
  if (p <= 0 || last_rx_[static_cast<std::size_t>(s)] < 0) return kNever;
  return last_rx_[static_cast<std::size_t>(s)] + cfg_.stale_periods * p;
}

std::int64_t ScoutMiniBase::age_ns(Stream s, std::int64_t now_ns) const {
  const std::int64_t t = last_rx_[static_cast<std::size_t>(s)];
  return t < 0 ? -1 : now_ns - t;
}

std::uint32_t ScoutMiniBase::active_causes(std::int64_t now_ns, bool judge_time) const {
  std::uint32_t c = 0;
  if (bus_off_) c |= kFaultBusOff;
  if (fb_.have_system) {
    const SystemState& s = fb_.system;
    if (s.vehicle_state == static_cast<std::uint8_t>(VehicleState::kEstop)) c |= kFaultEstop;
    if (s.vehicle_state == static_cast<std::uint8_t>(VehicleState::kException)) c |= kFaultSystemException;
    if (s.sc2_battery_fault() || (cfg_.battery_warning_is_fault && s.sc2_battery_warning())) c |= kFaultBatteryFault;
    if (s.sc2_rc_lost()) c |= kFaultRcLost;
    if (s.control_mode != static_cast<std::uint8_t>(ControlMode::kCan)) c |= kFaultRcOverride;
  }
  for (const MotorLowSpeed& m : fb_.motor_low) {
    if (m.any_fault()) c |= kFaultMotorDriver;
  }
  for (int s = 0; judge_time && s < kStreamCount; ++s) {
    const auto st = static_cast<Stream>(s);
    if (cfg_.stream_period_ns[static_cast<std::size_t>(s)] <= 0) continue;
    // A stream never seen counts as stale once we are past detection.
    if (last_rx_[static_cast<std::size_t>(s)] < 0 || now_ns >= stale_deadline(st)) c |= kFaultFeedbackStale;
  }
  return c;
}

void ScoutMiniBase::evaluate(std::int64_t now_ns, bool judge_time) {
  switch (state_) {
    case BaseState::kDetecting:
      if (v2_seen_ && !v1_seen_) {
        // Streams not yet seen get one staleness window from here before they count as silent.
        for (auto& t : last_rx_) {
          if (t < 0) t = now_ns;
        }
        enter(BaseState::kEnabling, now_ns);
      } else if (v1_seen_ && !v2_seen_) {
        enter(BaseState::kUnsupported, now_ns);
      } else if (judge_time && now_ns - state_since_ >= cfg_.detect_timeout_ns) {
        // Nothing (or both protocols) seen: no base we can drive.
        if (v1_seen_) {
          enter(BaseState::kUnsupported, now_ns);
        } else {
          raise(kFaultFeedbackStale, now_ns);
        }
      }
      break;
    case BaseState::kEnabling: {
      // While enabling, the control mode is not yet CAN by design; every other cause is a fault.
      const std::uint32_t c = active_causes(now_ns, judge_time) & ~kFaultRcOverride;
      if (c != 0) {
        raise(c, now_ns);
      } else if (fb_.have_system && fb_.system.control_mode == static_cast<std::uint8_t>(ControlMode::kCan)) {
        enter(BaseState::kReady, now_ns);
      } else if (judge_time && now_ns - state_since_ >= cfg_.enable_timeout_ns) {
        raise(kFaultEnableTimeout, now_ns);
      }
      break;
    }
    case BaseState::kReady: {
      const std::uint32_t c = active_causes(now_ns, judge_time);
      if (c != 0) raise(c, now_ns);
      break;
    }
    case BaseState::kFault: {
      const std::uint32_t c = active_causes(now_ns, judge_time);
      faults_ |= c & ~kFaultRcOverride;  // RC override is re-checked when enabling again
      break;
    }
    case BaseState::kUnsupported:
      break;
  }
}

void ScoutMiniBase::on_frame(const CanRx& rx) {
  ++counters_.frames;
  const std::int64_t t = rx.mono_time_ns;
  const CanFrame& f = rx.frame;
  if (f.error) {
    ++counters_.not_data;
    if ((f.id & CAN_ERR_BUSOFF) != 0) bus_off_ = true;
    if ((f.id & CAN_ERR_RESTARTED) != 0) bus_off_ = false;
    evaluate(t, false);
    return;
  }
  if (!f.extended && f.id == kIdV1MotionFeedback) v1_seen_ = true;
  auto d = decode(f);
  if (auto* fail = std::get_if<DecodeFailure>(&d)) {
    switch (fail->kind) {
      case DecodeError::kUnknownId:
        ++counters_.unknown_id;
        break;
      case DecodeError::kBadDlc:
        ++counters_.bad_dlc;
        break;
      case DecodeError::kBadFormat:
        ++counters_.bad_format;
        break;
      case DecodeError::kNotData:
        ++counters_.not_data;
        break;
    }
    last_decode_error_ = fail->message;
    evaluate(t, false);
    return;
  }
  ++counters_.decoded;
  bus_off_ = false;  // a frame got through: the bus is up
  const Message& m = std::get<Message>(d);
  if (const auto* s = std::get_if<SystemState>(&m)) {
    if (last_counter_ >= 0 && ((last_counter_ + 1) & 0xFF) != s->counter) ++counters_.counter_gaps;
    last_counter_ = s->counter;
    fb_.system = *s;
    fb_.have_system = true;
    last_rx_[kStreamSystem] = t;
  } else if (const auto* ms = std::get_if<MotionState>(&m)) {
    fb_.motion = *ms;
    last_rx_[kStreamMotion] = t;
    v2_seen_ = true;
  } else if (const auto* rc = std::get_if<RcState>(&m)) {
    fb_.rc = *rc;
    v2_seen_ = true;
  } else if (const auto* o = std::get_if<Odometry>(&m)) {
    fb_.odometry = *o;
    fb_.have_odometry = true;
    last_rx_[kStreamOdometry] = t;
  } else if (const auto* h = std::get_if<MotorHighSpeed>(&m)) {
    fb_.motor_high[static_cast<std::size_t>(h->motor)] = *h;
    last_rx_[kStreamMotorHigh] = t;
  } else if (const auto* l = std::get_if<MotorLowSpeed>(&m)) {
    fb_.motor_low[static_cast<std::size_t>(l->motor)] = *l;
  } else if (const auto* v = std::get_if<VersionResponse>(&m)) {
    fb_.version = *v;
  } else if (const auto* vt = std::get_if<VersionText>(&m)) {
    for (char ch : vt->chunk) fb_.version_text += (ch >= 0x20 && ch < 0x7F) ? ch : ' ';
    if (fb_.version_text.size() > 256) fb_.version_text.erase(0, fb_.version_text.size() - 256);
  }
  // Host->base frames from another node (commands, requests) are decoded and otherwise ignored.
  // What the frame says only: silence and timeouts are judged in poll(), once the caller has fed
  // what was queued. A frame read late (the thread was delayed) carries its read time, so judging
  // the other streams at it, before their frames queued behind it are read, would fault a base
  // that never went silent.
  evaluate(t, false);
}

void ScoutMiniBase::on_bus(const CanStats& stats, std::int64_t now_ns) {
  if (stats.bus_off_now && !bus_off_) {
    bus_off_ = true;
    evaluate(now_ns, false);
  }
}

void ScoutMiniBase::set_command(double linear_mps, double angular_radps, std::int64_t now_ns) {
  if (state_ != BaseState::kReady) return;
  wanted_ = MotionCommand{linear_mps, angular_radps, 0, 0};
  wanted_at_ = now_ns;
}

void ScoutMiniBase::clear_errors(std::int64_t now_ns) {
  clear_pending_ = true;
  (void)now_ns;
}

void ScoutMiniBase::request_version() { version_pending_ = true; }

void ScoutMiniBase::poll(std::int64_t now_ns, std::vector<CanFrame>& out) {
  evaluate(now_ns, true);
  if (clear_pending_) {
    out.push_back(encode(ErrorClear{0x00, cfg_.control_mode_dlc}));
    ++counters_.error_clears;
    clear_pending_ = false;
    if (state_ == BaseState::kFault) {
      const std::uint32_t blocking = active_causes(now_ns) & ~kFaultRcOverride;
      if (blocking == 0) {
        faults_ = 0;
        enter(v2_seen_ ? BaseState::kEnabling : BaseState::kDetecting, now_ns);
      } else {
        faults_ = blocking;  // what still holds
      }
    }
  }
  if (version_pending_) {
    out.push_back(encode(VersionRequest{false, 1}));
    out.push_back(encode(VersionRequest{true, 1}));
    version_pending_ = false;
  }
  if (state_ == BaseState::kEnabling && now_ns >= next_mode_request_) {
    out.push_back(encode(ControlModeSelect{ControlMode::kCan, cfg_.control_mode_dlc}));
    ++counters_.mode_requests;
    next_mode_request_ = now_ns + cfg_.enable_retry_ns;
  }
  const bool speaks_v2 = v2_seen_ && state_ != BaseState::kDetecting && state_ != BaseState::kUnsupported;
  if (speaks_v2 && now_ns >= next_motion_) {
    MotionCommand cmd{};
    if (state_ == BaseState::kReady && wanted_at_ >= 0 && now_ns - wanted_at_ <= cfg_.command_max_age_ns) cmd = wanted_;
    const CanFrame f = encode(cmd, cfg_.limits);
    out.push_back(f);
    last_sent_ = as_sent(f);
    ++counters_.motion_sent;
    next_motion_ += cfg_.command_period_ns;
    if (next_motion_ <= now_ns) next_motion_ = now_ns + cfg_.command_period_ns;  // fell behind: no burst
  }
}

std::int64_t ScoutMiniBase::next_deadline() const {
  std::int64_t d = kNever;
  const bool speaks_v2 = v2_seen_ && state_ != BaseState::kDetecting && state_ != BaseState::kUnsupported;
  if (speaks_v2) d = std::min(d, next_motion_);
  if (clear_pending_ || version_pending_) d = std::min(d, state_since_);
  switch (state_) {
    case BaseState::kDetecting:
      d = std::min(d, state_since_ + cfg_.detect_timeout_ns);
      break;
    case BaseState::kEnabling:
      d = std::min({d, next_mode_request_, state_since_ + cfg_.enable_timeout_ns});
      break;
    default:
      break;
  }
  if (state_ == BaseState::kReady || state_ == BaseState::kEnabling) {
    for (int s = 0; s < kStreamCount; ++s) d = std::min(d, stale_deadline(static_cast<Stream>(s)));
  }
  return d;
}

Status BaseLink::spin_until(std::int64_t until_mono_ns, const Clock& clock) {
  for (;;) {
    // What is already queued first (bounded): poll() judges the feedback's silence, and frames a
    // delayed thread has not read yet are not silence.
    for (int k = 0; k < 256; ++k) {
      auto rx = bus_.receive(clock.now_ns());
      if (!rx) return rx.error();
      if (!rx->has_value()) break;
      base_.on_frame(**rx);
    }
    std::int64_t now = clock.now_ns();
    out_.clear();
    base_.poll(now, out_);
    for (const CanFrame& f : out_) {
      // A command that cannot leave within a quarter period is stale by the time it would.
      auto r = bus_.send(f, now + base_.config().command_period_ns / 4);
      if (!r) return r.error();
      if (*r == SendOutcome::kFull) ++send_full_;
    }
    base_.on_bus(bus_.stats(), now);
    now = clock.now_ns();
    if (now >= until_mono_ns) return ok_status();
    const std::int64_t wake = std::min(until_mono_ns, base_.next_deadline());
    // Drain everything that is already there, then wait for more until the next deadline.
    for (;;) {
      auto rx = bus_.receive(wake);
      if (!rx) return rx.error();
      if (!rx->has_value()) break;
      base_.on_frame(**rx);
      if (clock.now_ns() >= base_.next_deadline()) break;
    }
  }
}

}  // namespace msvs::agilex
