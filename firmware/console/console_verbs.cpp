#include "console_verbs.hpp"

#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <sstream>

#include "console.hpp"  // suggest_command

namespace msvs {

std::string fmt(const char* f, ...) {
  char b[512];
  va_list ap;
  va_start(ap, f);
  std::vsnprintf(b, sizeof b, f, ap);
  va_end(ap);
  return b;
}

namespace {

std::string status_text(ConsoleTarget& t, const std::string&, const std::string&) {
  LoopStatus s;
  LoopPerf p;
  t.read_status(s, p);
  std::string r =
      fmt("state %s%s reference %s iteration %d cycle %llu\n", to_string(s.state), s.estop ? " (e-stop latched)" : "",
          s.reference_ready ? "ready" : "none", s.iteration, static_cast<unsigned long long>(s.cycle));
  r += fmt("rmse %.5f estimate x %+.4f m y %+.4f m yaw %+.3f deg boost %.2f dt %.3f s\n", s.rmse, s.goal(0), s.goal(1),
           s.goal(2) * 180 / M_PI, s.boost, s.dt);
  r += fmt("command v %+.4f m/s w %+.4f rad/s; base %s sent v %+.4f w %+.4f measured v %+.4f w %+.4f\n", s.command.v,
           s.command.w, s.base.state, s.base.v_sent, s.base.w_sent, s.base.v_measured, s.base.w_measured);
  r += fmt("safety [%s] fault [%s] %s\n", safety_cause_names(s.safety).c_str(), safety_cause_names(s.fault).c_str(),
           s.fault_text);
  r += fmt("frame %llu age %.1f ms", static_cast<unsigned long long>(s.frame_sequence),
           s.frame_age_ns < 0 ? -1.0 : static_cast<double>(s.frame_age_ns) * 1e-6);
  if (const std::string tr = t.truth(); !tr.empty()) r += "\n" + tr;
  return r;
}

std::string perf_text(ConsoleTarget& t, const std::string&, const std::string&) {
  LoopStatus s;
  LoopPerf p;
  t.read_status(s, p);
  std::string r = fmt("%-8s %8s %8s %8s %8s %9s\n", "stage", "last", "mean", "max", "budget", "overruns");
  for (int k = 0; k < kStageCount; ++k) {
    const StagePerf& sp = p.stage[static_cast<std::size_t>(k)];
    r += fmt("%-8s %8.2f %8.2f %8.2f %8.2f %9llu\n", stage_name(k), sp.last_ms,
             sp.count ? sp.sum_ms / static_cast<double>(sp.count) : 0.0, sp.max_ms, sp.budget_ms,
             static_cast<unsigned long long>(sp.overruns));
  }
  r += fmt("cycles %llu slips %llu no_frame %llu frames_used %llu rate %.1f Hz",
           static_cast<unsigned long long>(p.cycles), static_cast<unsigned long long>(p.slips),
           static_cast<unsigned long long>(p.no_frame), static_cast<unsigned long long>(p.frames_used),
           t.config().loop_rate_hz);
  return r;
}

std::string param(ConsoleTarget& t, const std::string& a, const std::string& b) {
  if (a == "list") {
    const RunConfig c = t.config();
    std::string r;
    for (const ParamInfo& pi : config_schema())
      r += pi.key + " = " + get_param(c, pi.key).value() + (pi.live ? "  (live)" : "") + "\n";
    return r;
  }
  if (a == "get") {
    auto v = get_param(t.config(), b);
    return v ? b + " = " + v.value() : "error: " + v.error().message;
  }
  if (a == "set") {
    const auto sp = b.find(' ');
    if (sp == std::string::npos) return "error: usage: param set KEY VALUE";
    const std::string key = b.substr(0, sp), val = b.substr(sp + 1);
    auto st = t.post_param(key, val);
    return st ? "ok: " + key + " = " + val + " (applied at the next cycle)" : "error: " + st.error().message;
  }
  return "error: usage: param get KEY | param set KEY VALUE | param list";
}

std::string log_level(ConsoleTarget& t, const std::string& a, const std::string& b) {
  if (a != "level") return "error: usage: log level [error|warn|info|debug]";
  if (b.empty()) return "log.level = " + t.config().log_level;
  auto st = t.post_param("log.level", b);
  return st ? "ok: log level " + b : "error: " + st.error().message;
}

}  // namespace

const std::vector<ConsoleVerb>& console_verbs() {
  static const std::vector<ConsoleVerb> v = {
      {"help", "help                     this text",
       [](ConsoleTarget&, const std::string&, const std::string&) { return console_help(); }},
      {"status", "status                   state, errors, command, base, camera", status_text},
      {"perf", "perf                     per-stage timings (last/mean/max ms, budget, overruns), slips", perf_text},
      {"param",
       "param get KEY            a config value (param list: every key)\n"
       "param set KEY VALUE      change a live parameter (applied between cycles)",
       param},
      {"start", "start                    servo to the reference",
       [](ConsoleTarget& t, const std::string&, const std::string&) {
         t.post(Request::kStart);
         return std::string("ok: start requested");
       }},
      {"stop", "stop                     zero command, STOPPED",
       [](ConsoleTarget& t, const std::string&, const std::string&) {
         t.post(Request::kStop);
         return std::string("ok: stop requested");
       }},
      {"estop", "estop                    latched stop (until clear)",
       [](ConsoleTarget& t, const std::string&, const std::string&) {
         t.post(Request::kEstop);
         return std::string("ok: e-stop (latched until clear)");
       }},
      {"clear", "clear                    clear FAULT or e-stop, clear base errors",
       [](ConsoleTarget& t, const std::string&, const std::string&) {
         t.post(Request::kClear);
         return std::string("ok: clear requested");
       }},
      {"ref", "ref capture              capture the reference view",
       [](ConsoleTarget& t, const std::string& a, const std::string&) {
         if (a != "capture") return std::string("error: usage: ref capture");
         t.post(Request::kRefCapture);
         return std::string("ok: reference capture requested");
       }},
      {"can", "can stats                bus and base counters",
       [](ConsoleTarget& t, const std::string& a, const std::string&) {
         return a == "stats" ? t.can_report() : std::string("error: usage: can stats");
       }},
      {"camera", "camera stats             frame health counters",
       [](ConsoleTarget& t, const std::string& a, const std::string&) {
         return a == "stats" ? t.camera_report() : std::string("error: usage: camera stats");
       }},
      {"telemetry", "telemetry stats          recorder and live-view counters (messages, drops, clients)",
       [](ConsoleTarget& t, const std::string& a, const std::string&) {
         return a == "stats" ? t.telemetry_report() : std::string("error: usage: telemetry stats");
       }},
      {"bridge", "bridge stats             ROS 2 bridge link: connection, messages, errors, teleoperation",
       [](ConsoleTarget& t, const std::string& a, const std::string&) {
         return a == "stats" ? t.bridge_report() : std::string("error: usage: bridge stats");
       }},
      {"log", "log level [LEVEL]        error | warn | info | debug", log_level},
      {"version", "version", [](ConsoleTarget& t, const std::string&, const std::string&) { return t.version(); }},
      {"sim", "sim busoff | sim teleport X Y YAW_DEG   simulated hardware: inject a bus-off, carry the base",
       [](ConsoleTarget& t, const std::string& a, const std::string& b) { return t.sim(a, b); }},
  };
  return v;
}

std::string console_help() {
  std::string h;
  for (const ConsoleVerb& v : console_verbs()) {
    if (!h.empty()) h += "\n";
    h += v.usage;
  }
  return h;
}

std::string console_dispatch(ConsoleTarget& t, const std::string& line) {
  std::istringstream in(line);
  std::string w, a, b;
  in >> w >> a;
  std::getline(in >> std::ws, b);
  if (w.empty()) return "";
  for (const ConsoleVerb& v : console_verbs())
    if (w == v.name) return v.run(t, a, b);
  std::vector<std::string> names;
  for (const ConsoleVerb& v : console_verbs()) names.emplace_back(v.name);
  const std::string sug = suggest_command(w, names);
  return "error: unknown command '" + w + "'" + (sug.empty() ? "" : " (did you mean '" + sug + "'?)") + "; type help";
}

}  // namespace msvs
