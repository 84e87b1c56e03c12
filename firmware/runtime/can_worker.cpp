#include "can_worker.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "msvs/drivers/socketcan.hpp"

namespace msvs {

void CanWorker::start(const ThreadClass& cls) {
  base_.start(clock_.now_ns());
  t_ = std::thread([this, cls] {
    if (const std::string w = apply_thread_class(cls); !w.empty())
      std::fprintf(stderr, "msvs run: warning: %s\n", w.c_str());
    sched_ = describe_current_thread();
    started_ = true;
    run();
  });
  while (!started_) std::this_thread::sleep_for(std::chrono::milliseconds(1));
}

void CanWorker::stop() {
  stop_ = true;
  if (t_.joinable()) t_.join();
}

void CanWorker::command(double v, double w, std::int64_t now) {
  std::lock_guard<PiMutex> l(m_);
  // IDLE with a live teleoperation twist: the loop's zero yields to it until it expires.
  if (now < teleop_allowed_until_ && teleop_until_ > now) return;
  base_.set_command(v, w, now);
}

void CanWorker::allow_teleop(bool allowed, std::int64_t now) {
  std::lock_guard<PiMutex> l(m_);
  if (!allowed && teleop_until_ > 0) {  // leaving IDLE: the teleoperation twist ends now
    teleop_until_ = 0;
    base_.set_command(0, 0, now);
  }
  // The permission lapses unless renewed: a loop that stops cycling stops teleoperation too.
  teleop_allowed_until_ = allowed ? now + base_.config().command_max_age_ns : 0;
}

bool CanWorker::teleop(double v, double w, std::int64_t now, std::int64_t expires) {
  std::lock_guard<PiMutex> l(m_);
  if (now >= teleop_allowed_until_) {
    ++teleop_.refused;
    return false;
  }
  teleop_until_ = expires;
  base_.set_command(v, w, now);
  ++teleop_.accepted;
  return true;
}

void CanWorker::teleop_end(std::int64_t now) {
  std::lock_guard<PiMutex> l(m_);
  if (teleop_until_ == 0) return;
  teleop_until_ = 0;
  base_.set_command(0, 0, now);
}

CanWorker::TeleopCounters CanWorker::teleop_counters() const {
  std::lock_guard<PiMutex> l(m_);
  TeleopCounters c = teleop_;
  c.allowed = teleop_allowed_until_ > 0;
  c.active = teleop_until_ > 0;
  return c;
}

BaseSnapshot CanWorker::snapshot(std::int64_t) const {
  std::lock_guard<PiMutex> l(m_);
  BaseSnapshot s;
  s.ready = base_.state() == agilex::BaseState::kReady;
  s.state = agilex::to_string(base_.state());
  s.faults = base_.faults();
  s.v_measured = base_.feedback().motion.linear_mps;
  s.w_measured = base_.feedback().motion.angular_radps;
  s.v_sent = base_.last_sent().linear_mps;
  s.w_sent = base_.last_sent().angular_radps;
  s.odom_valid = odom_t_ > 0;
  s.odom_x = ox_;
  s.odom_y = oy_;
  s.odom_yaw = oyaw_;
  return s;
}

void CanWorker::clear_errors(std::int64_t now) {
  std::lock_guard<PiMutex> l(m_);
  base_.clear_errors(now);
}

std::optional<OdomSample> CanWorker::odometry_at(std::int64_t t) const {
  std::lock_guard<PiMutex> l(m_);
  return history_.at(t);
}

std::string CanWorker::report() const {
  const CanStats s = bus_.stats();
  std::lock_guard<PiMutex> l(m_);
  const agilex::BaseCounters& c = base_.counters();
  std::ostringstream o;
  o << "bus " << bus_.name() << ": tx " << s.tx << " tx_full " << s.tx_full << " rx " << s.rx << " errors " << s.errors
    << " overflow " << s.overflow << " bus_off " << s.bus_off << " io_errors " << s.io_errors << "\n"
    << "base " << agilex::to_string(base_.state()) << " faults [" << agilex::fault_names(base_.faults()) << "]: frames "
    << c.frames << " decoded " << c.decoded << " unknown_id " << c.unknown_id << " bad_dlc " << c.bad_dlc
    << " bad_format " << c.bad_format << " motion_sent " << c.motion_sent << " fault_entries " << c.fault_entries
    << "\n"
    << "last sent v " << base_.last_sent().linear_mps << " m/s w " << base_.last_sent().angular_radps
    << " rad/s; measured v " << base_.feedback().motion.linear_mps << " w " << base_.feedback().motion.angular_radps;
  return o.str();
}

BaseTelemetry CanWorker::telemetry() const {
  BaseTelemetry t;
  t.bus = bus_.stats();
  std::lock_guard<PiMutex> l(m_);
  const agilex::BaseFeedback& fb = base_.feedback();
  const agilex::BaseCounters& c = base_.counters();
  t.state = agilex::to_string(base_.state());
  t.faults = base_.faults();
  t.fault_names = agilex::fault_names(base_.faults());
  t.have_system = fb.have_system;
  t.battery_v = fb.system.battery_v;
  t.control_mode = fb.system.control_mode;
  t.vehicle_state = fb.system.vehicle_state;
  t.v_measured = fb.motion.linear_mps;
  t.w_measured = fb.motion.angular_radps;
  t.v_sent = base_.last_sent().linear_mps;
  t.w_sent = base_.last_sent().angular_radps;
  t.decoded = c.decoded;
  t.unknown_id = c.unknown_id;
  t.bad_dlc = c.bad_dlc;
  t.bad_format = c.bad_format;
  t.fault_entries = c.fault_entries;
  return t;
}

void CanWorker::run() {
  while (!stop_) {
    // What is already queued first (up to a bound, so a flood cannot hold the commands back): a
    // thread the OS delayed past a feedback deadline must not judge the feedback stale while the
    // frames wait in its socket.
    for (int k = 0; k < 256 && take(clock_.now_ns()); ++k) {
    }
    std::int64_t wake = 0;
    {
      std::lock_guard<PiMutex> l(m_);
      const std::int64_t now = clock_.now_ns();
      // The teleoperation source went silent, or the loop stopped allowing it.
      if (teleop_until_ > 0 && (now >= teleop_until_ || now >= teleop_allowed_until_)) {
        teleop_until_ = 0;
        base_.set_command(0, 0, now);
        ++teleop_.expired;
      }
      out_.clear();
      base_.poll(now, out_);
      base_.on_bus(bus_.stats(), now);
      wake = std::min(base_.next_deadline(), now + 20'000'000);
      if (teleop_until_ > 0) wake = std::min(wake, teleop_until_);
    }
    for (const CanFrame& f : out_) {
      auto r = bus_.send(f, clock_.now_ns() + 5'000'000);
      if (!r) err_ = r.error().message;
      if (tap_on_ && r && *r == SendOutcome::kSent) tap_.push(CanRx{f, realtime_ns(), clock_.now_ns()});
    }
    while (clock_.now_ns() < wake && take(wake)) {
    }
    beat_.fetch_add(1);
  }
  // Leaving: the last word on the bus is a zero command.
  std::lock_guard<PiMutex> l(m_);
  base_.set_command(0, 0, clock_.now_ns());
  out_.clear();
  base_.poll(clock_.now_ns() + base_.config().command_period_ns, out_);
  for (const CanFrame& f : out_) (void)bus_.send(f, clock_.now_ns() + 5'000'000);
}

// One received frame (waiting until `deadline` at most) into the driver; false when none came.
bool CanWorker::take(std::int64_t deadline) {
  auto rx = bus_.receive(deadline);
  if (!rx) {
    err_ = rx.error().message;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    return false;
  }
  if (!rx->has_value()) return false;
  if (tap_on_) tap_.push(**rx);
  std::lock_guard<PiMutex> l(m_);
  base_.on_frame(**rx);
  if ((*rx)->frame.id == agilex::kIdMotionState && !(*rx)->frame.error) integrate((*rx)->mono_time_ns);
  return true;
}

// Dead reckoning on the base's motion-state feedback (midpoint heading), under m_.
void CanWorker::integrate(std::int64_t t) {
  const double v = base_.feedback().motion.linear_mps, w = base_.feedback().motion.angular_radps;
  if (odom_t_ > 0 && t > odom_t_) {
    const double dt = std::min(static_cast<double>(t - odom_t_) * 1e-9, 0.1);
    const double ym = oyaw_ + 0.5 * w * dt;
    ox_ += v * std::cos(ym) * dt;
    oy_ += v * std::sin(ym) * dt;
    oyaw_ += w * dt;
  }
  odom_t_ = t;
  history_.push({t, ox_, oy_, oyaw_});
}

}  // namespace msvs
