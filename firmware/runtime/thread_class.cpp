#include "thread_class.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

namespace msvs {

Result<std::vector<int>> parse_cpu_list(const std::string& text, const std::string& key) {
  std::vector<int> cpus;
  std::size_t i = 0;
  auto bad = [&](const std::string& why) -> Result<std::vector<int>> {
    return bad_input(key + ": '" + text + "' is not a CPU list (" + why + "; e.g. \"1\", \"0-2\", \"0,2-3\")");
  };
  auto number = [&](int& out) {
    if (i >= text.size() || text[i] < '0' || text[i] > '9') return false;
    long v = 0;
    while (i < text.size() && text[i] >= '0' && text[i] <= '9') {
      v = v * 10 + (text[i++] - '0');
      if (v >= CPU_SETSIZE) return false;
    }
    out = static_cast<int>(v);
    return true;
  };
  while (i < text.size()) {
    int a = 0, b = 0;
    if (!number(a))
      return bad("expected a CPU number below " + std::to_string(CPU_SETSIZE) + " at offset " + std::to_string(i));
    b = a;
    if (i < text.size() && text[i] == '-') {
      ++i;
      if (!number(b)) return bad("expected the range's end at offset " + std::to_string(i));
      if (b < a) return bad("range " + std::to_string(a) + "-" + std::to_string(b) + " runs backwards");
    }
    for (int c = a; c <= b; ++c) cpus.push_back(c);
    if (i < text.size()) {
      if (text[i] != ',') return bad(std::string("unexpected '") + text[i] + "' at offset " + std::to_string(i));
      ++i;
      if (i == text.size()) return bad("trailing comma");
    }
  }
  std::sort(cpus.begin(), cpus.end());
  cpus.erase(std::unique(cpus.begin(), cpus.end()), cpus.end());
  return cpus;
}

int usable_cpus() {
  cpu_set_t s;
  CPU_ZERO(&s);
  if (sched_getaffinity(0, sizeof s, &s) != 0) return 1;
  return std::max(1, CPU_COUNT(&s));
}

int fusion_pool_threads(int configured, int cpus) {
  if (configured > 0) return configured;
  return std::max(1, cpus - 1);
}

std::string apply_thread_class(const ThreadClass& c) {
  std::string warn;
  auto add = [&](const std::string& w) {
    if (!warn.empty()) warn += "; ";
    warn += w;
  };
  bool fifo = false;
  if (c.rt_priority > 0) {
    sched_param sp{};
    sp.sched_priority = std::min(c.rt_priority, sched_get_priority_max(SCHED_FIFO));
    fifo = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
    if (!fifo) add("SCHED_FIFO " + std::to_string(c.rt_priority) + " not allowed, nice " + std::to_string(c.nice));
  }
  if (!fifo) {
    sched_param sp{};
    (void)pthread_setschedparam(pthread_self(), SCHED_OTHER, &sp);  // a thread created by a FIFO one inherits FIFO
    // setpriority on a thread id sets that thread's nice level only (Linux; setpriority(2) NOTES).
    if (::setpriority(PRIO_PROCESS, static_cast<id_t>(::gettid()), c.nice) != 0)
      add("nice " + std::to_string(c.nice) + " not allowed (" + std::strerror(errno) + ")");
  }
  if (!c.cpus.empty()) {
    cpu_set_t allowed, want;
    CPU_ZERO(&allowed);
    CPU_ZERO(&want);
    (void)sched_getaffinity(0, sizeof allowed, &allowed);
    std::string missing;
    for (int cpu : c.cpus) {
      const auto u = static_cast<std::size_t>(cpu);
      if (CPU_ISSET(u, &allowed)) {
        CPU_SET(u, &want);
      } else {
        if (!missing.empty()) missing += ',';
        missing += std::to_string(cpu);
      }
    }
    if (!missing.empty()) add("CPU " + missing + " not available to this process");
    if (CPU_COUNT(&want) > 0 && pthread_setaffinity_np(pthread_self(), sizeof want, &want) != 0)
      add(std::string("affinity refused (") + std::strerror(errno) + ")");
  }
  return warn.empty() ? warn : std::string(c.name) + " thread: " + warn;
}

std::string describe_current_thread() {
  int policy = 0;
  sched_param sp{};
  (void)pthread_getschedparam(pthread_self(), &policy, &sp);
  std::string s = policy == SCHED_FIFO ? "SCHED_FIFO " + std::to_string(sp.sched_priority)
                  : policy == SCHED_RR ? "SCHED_RR " + std::to_string(sp.sched_priority)
                                       : "SCHED_OTHER nice " +
                                             std::to_string(::getpriority(PRIO_PROCESS, static_cast<id_t>(::gettid())));
  cpu_set_t set;
  CPU_ZERO(&set);
  if (pthread_getaffinity_np(pthread_self(), sizeof set, &set) == 0) {
    std::string cpus;
    for (std::size_t c = 0; c < CPU_SETSIZE; ++c) {
      if (!CPU_ISSET(c, &set)) continue;
      if (!cpus.empty()) cpus += ',';
      cpus += std::to_string(c);
    }
    s += " cpus " + cpus;
  }
  return s;
}

}  // namespace msvs
