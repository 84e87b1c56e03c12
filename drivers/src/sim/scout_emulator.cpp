// Emulated SCOUT MINI (see the header for behaviour and the stated assumptions).
#include "msvs/drivers/scout_emulator.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace msvs::agilex {
namespace {
double approach(double current, double target, double max_step) {
  const double d = std::clamp(target - current, -max_step, max_step);
  return current + d;
}
}  // namespace

ScoutMiniEmulator::ScoutMiniEmulator(const EmulatorConfig& cfg) : cfg_(cfg), odom_(cfg.odometry) {}

void ScoutMiniEmulator::start(std::int64_t now_ns) {
  t_ = now_ns;
  next_system_ = now_ns;
  next_fast_ = now_ns;
  next_slow_ = now_ns;
}

bool ScoutMiniEmulator::may_move(std::int64_t now_ns) const {
  if (mode_ != ControlMode::kCan || faults_.estop || faults_.battery_fault || faults_.rc_override) return false;
  return last_cmd_ns_ >= 0 && now_ns - last_cmd_ns_ <= cfg_.command_timeout_ns;
}

void ScoutMiniEmulator::on_frame(const CanFrame& f, std::int64_t now_ns) {
  integrate(now_ns);
  ++counters_.rx;
  auto d = decode(f);
  const Message* m = std::get_if<Message>(&d);
  if (m == nullptr) {
    ++counters_.undecodable;
    return;
  }
  if (const auto* c = std::get_if<MotionCommand>(m)) {
    if (mode_ == ControlMode::kCan && !faults_.rc_override && !faults_.estop && !faults_.battery_fault) {
      last_cmd_ = *c;
      last_cmd_ns_ = now_ns;
      ++counters_.commands_accepted;
    } else {
      ++counters_.commands_ignored;  // standby, RC authority or a stop condition
    }
  } else if (const auto* s = std::get_if<ControlModeSelect>(m)) {
    ++counters_.mode_requests;
    if (!faults_.rc_override) mode_ = s->mode == ControlMode::kRc ? mode_ : s->mode;
  } else if (std::get_if<ErrorClear>(m) != nullptr) {
    ++counters_.error_clears;
  } else if (const auto* v = std::get_if<VersionRequest>(m)) {
    ++counters_.version_requests;
    if (v->text_id) {
      static const char kText[] = "msvs-scout-emu SCOUT MINI V2 emulator ";
      for (std::size_t i = 0; i + 8 <= sizeof kText - 1; i += 8) {
        VersionText t;
        std::memcpy(t.chunk.data(), kText + i, 8);
        pending_replies_.push_back(encode(t));
      }
    } else {
      pending_replies_.push_back(encode(VersionResponse{0x0102, 0x0103, 0x0208, 0x0105}));
    }
  }
}

void ScoutMiniEmulator::teleport(double x_m, double y_m, double yaw_rad) {
  truth_.x_m = x_m;
  truth_.y_m = y_m;
  truth_.yaw_rad = yaw_rad;
  truth_.v_mps = 0;
  truth_.w_radps = 0;
  truth_.wheel_v = 0;
  truth_.wheel_w = 0;
}

void ScoutMiniEmulator::integrate(std::int64_t now_ns) {
  if (now_ns <= t_) return;
  // Fixed 1 ms sub-steps so the motion does not depend on how often we are called.
  constexpr std::int64_t kStep = 1'000'000;
  while (t_ < now_ns) {
    const std::int64_t h = std::min(kStep, now_ns - t_);
    const double dt = static_cast<double>(h) * 1e-9;
    double v_target = 0, w_target = 0;
    if (may_move(t_)) {
      v_target = std::clamp(last_cmd_.linear_mps, -cfg_.limits.max_linear_mps, cfg_.limits.max_linear_mps);
      w_target = std::clamp(last_cmd_.angular_radps, -cfg_.limits.max_angular_radps, cfg_.limits.max_angular_radps);
    }
    // E-stop stops at once; otherwise the drive ramps. The body moves with the wheels less the slip
    // and the odometry's scale error (odometry_errors.hpp).
    if (faults_.estop) {
      truth_.wheel_v = 0;
      truth_.wheel_w = 0;
    } else {
      truth_.wheel_v = approach(truth_.wheel_v, v_target, cfg_.max_linear_accel * dt);
      truth_.wheel_w = approach(truth_.wheel_w, w_target, cfg_.max_angular_accel * dt);
    }
    odom_.truth(truth_.wheel_v, truth_.wheel_w, t_, truth_.v_mps, truth_.w_radps);
    // Unicycle integration at the mid-point heading (skid-steer: no lateral slip modelled).
    const double yaw_mid = truth_.yaw_rad + 0.5 * truth_.w_radps * dt;
    truth_.x_m += truth_.v_mps * std::cos(yaw_mid) * dt;
    truth_.y_m += truth_.v_mps * std::sin(yaw_mid) * dt;
    truth_.yaw_rad += truth_.w_radps * dt;
    truth_.left_m += (truth_.wheel_v - 0.5 * cfg_.track_m * truth_.wheel_w) * dt;
    truth_.right_m += (truth_.wheel_v + 0.5 * cfg_.track_m * truth_.wheel_w) * dt;
    t_ += h;
  }
}

void ScoutMiniEmulator::publish_system(std::vector<CanFrame>& out) {
  SystemState s;
  s.vehicle_state = static_cast<std::uint8_t>(faults_.estop ? VehicleState::kEstop : VehicleState::kNormal);
  s.control_mode = static_cast<std::uint8_t>(faults_.rc_override ? ControlMode::kRc : mode_);
  s.battery_v = faults_.battery_fault ? 21.5 : cfg_.battery_v;
  s.fault_byte4 = static_cast<std::uint8_t>((faults_.battery_fault ? 0x01 : 0) | (faults_.rc_lost ? 0x04 : 0));
  s.counter = counter_++;
  out.push_back(encode(s));
}

void ScoutMiniEmulator::publish_fast(std::vector<CanFrame>& out) {
  double v = 0, w = 0;
  odom_.report(truth_.wheel_v, truth_.wheel_w, v, w);
  out.push_back(encode(MotionState{v, w, 0, 0}));
  const double wl = (truth_.wheel_v - 0.5 * cfg_.track_m * truth_.wheel_w) / cfg_.wheel_radius_m;  // rad/s
  const double wr = (truth_.wheel_v + 0.5 * cfg_.track_m * truth_.wheel_w) / cfg_.wheel_radius_m;
  const double k_rpm = cfg_.gear_ratio * 60.0 / (2.0 * M_PI);
  const double k_pulses = cfg_.gear_ratio * cfg_.pulses_per_motor_rev / (2.0 * M_PI * cfg_.wheel_radius_m);
  for (int m = 0; m < 4; ++m) {
    const bool right = m < 2;
    MotorHighSpeed h;
    h.motor = m;
    h.rpm = static_cast<std::int16_t>(std::lround((right ? wr : wl) * k_rpm));
    h.current_a = 0.5 + 2.0 * std::abs(truth_.wheel_v);
    h.pulses =
        static_cast<std::int32_t>(std::llround((right ? truth_.right_m : truth_.left_m) * k_pulses) & 0xFFFFFFFF);
    out.push_back(encode(h));
  }
  out.push_back(encode(Odometry{static_cast<std::int32_t>(std::lround(truth_.left_m * 1000.0)),
                                static_cast<std::int32_t>(std::lround(truth_.right_m * 1000.0))}));
}

void ScoutMiniEmulator::publish_slow(std::vector<CanFrame>& out) {
  for (int m = 0; m < 4; ++m) {
    MotorLowSpeed l;
    l.motor = m;
    l.driver_voltage_v = faults_.battery_fault ? 21.5 : cfg_.battery_v;
    l.driver_temp_c = 35;
    l.motor_temp_c = 30;
    l.driver_state = (faults_.motor_fault && m == 0) ? 0x04 : 0x00;  // SC2 bit2: motor over-current
    out.push_back(encode(l));
  }
}

void ScoutMiniEmulator::step(std::int64_t now_ns, std::vector<CanFrame>& out) {
  integrate(now_ns);
  if (rc_was_on_ && !faults_.rc_override) mode_ = ControlMode::kStandby;  // stated assumption
  rc_was_on_ = faults_.rc_override;
  const std::size_t before = out.size();
  for (const CanFrame& r : pending_replies_) out.push_back(r);
  pending_replies_.clear();
  auto due = [&](std::int64_t& next, std::int64_t period) {
    if (now_ns < next) return false;
    next += period;
    if (next <= now_ns) next = now_ns + period;
    return true;
  };
  const bool sys = due(next_system_, cfg_.system_period_ns);
  const bool fast = due(next_fast_, cfg_.fast_period_ns);
  const bool slow = due(next_slow_, cfg_.slow_period_ns);
  if (!faults_.silence) {
    if (sys) publish_system(out);
    if (fast) publish_fast(out);
    if (slow) publish_slow(out);
  }
  counters_.tx += out.size() - before;
}

std::int64_t ScoutMiniEmulator::next_deadline() const {
  if (!pending_replies_.empty()) return t_;
  return std::min({next_system_, next_fast_, next_slow_});
}

}  // namespace msvs::agilex
