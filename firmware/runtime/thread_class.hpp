// Scheduling classes of the firmware's threads (Linux): the CAN thread (50 Hz commands, feedback
// freshness, the command-age cut-off) above the loop thread, and both above fusion. Each class is a
// SCHED_FIFO priority where the process may use one (root, CAP_SYS_NICE or RLIMIT_RTPRIO), a nice
// level otherwise, and an optional CPU set. Fusion always runs at SCHED_OTHER with a positive nice
// level, on its own workers (the loop thread waits for them, it never runs a kernel), so a fusion
// stage busy on every core still leaves the CPU to the safety path: the kernel's FIFO class runs
// before any SCHED_OTHER thread (sched(7)).
#pragma once

#include <string>
#include <vector>

#include "msvs/hal/status.hpp"

namespace msvs {

struct ThreadClass {
  const char* name = "";  // for messages: "loop", "can", "fusion"
  int rt_priority = 0;    // SCHED_FIFO priority (1..99); 0: SCHED_OTHER
  int nice = 0;           // the nice level under SCHED_OTHER (also the fallback when FIFO is refused)
  std::vector<int> cpus;  // CPU affinity; empty: any CPU
};

// "0", "1-3", "0,2-3" -> the CPU numbers (sorted, unique); "" -> empty. `key` names the config key
// in the error.
Result<std::vector<int>> parse_cpu_list(const std::string& text, const std::string& key);

// Number of CPUs this process may run on (its affinity mask at start).
int usable_cpus();

// Applies the class to the calling thread. Returns a warning ("" when everything was granted): a
// refused SCHED_FIFO falls back to SCHED_OTHER at the class's nice level, a refused nice level or an
// affinity naming CPUs outside the process's set are reported and skipped.
std::string apply_thread_class(const ThreadClass& c);

// What the calling thread runs with, as "SCHED_FIFO 11" / "SCHED_OTHER nice 10", plus its CPUs.
std::string describe_current_thread();

// The fusion pool's size: `configured` threads, or with 0 one fewer than the usable CPUs (at
// least 1), so fusion cannot occupy every core.
int fusion_pool_threads(int configured, int cpus);

}  // namespace msvs
