// Thread classes of the firmware: CPU lists parse (and bad ones are refused naming the key), the
// fusion pool's automatic size leaves a CPU free, a class applied to a thread takes effect (nice
// level, affinity; SCHED_FIFO where the process may use it, a named fallback where not).
#include <gtest/gtest.h>
#include <pthread.h>
#include <sched.h>
#include <sys/resource.h>
#include <unistd.h>

#include <thread>

#include "config.hpp"
#include "thread_class.hpp"

namespace msvs {
namespace {

TEST(ThreadClass, CpuLists) {
  EXPECT_EQ(parse_cpu_list("", "k").value(), std::vector<int>{});
  EXPECT_EQ(parse_cpu_list("3", "k").value(), std::vector<int>{3});
  EXPECT_EQ(parse_cpu_list("0-2", "k").value(), (std::vector<int>{0, 1, 2}));
  EXPECT_EQ(parse_cpu_list("5,0-1,1", "k").value(), (std::vector<int>{0, 1, 5}));
  for (const char* bad : {"a", "1-", "3-1", "1,", ",1", "1 2", "-1", "99999"}) {
    auto r = parse_cpu_list(bad, "fusion.cpus");
    ASSERT_FALSE(r.ok()) << bad;
    EXPECT_EQ(r.error().message.rfind(std::string("fusion.cpus: '") + bad + "' is not a CPU list", 0), 0u)
        << r.error().message;
  }
}

TEST(ThreadClass, ConfigRefusesABadCpuList) {
  auto c = parse_run_config("[fusion]\ncpus = \"0-\"\n", "robot.toml");
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.error().message.find("robot.toml: fusion.cpus: '0-' is not a CPU list"), std::string::npos)
      << c.error().message;
  c = parse_run_config("[can]\ncpus = \"1\"\nrt_priority = 40\n[loop]\ncpus = \"0,1\"\n", "robot.toml");
  ASSERT_TRUE(c.ok()) << c.error().message;
  EXPECT_EQ(c->can_cpus, "1");
  EXPECT_EQ(c->can_rt_priority, 40);
}

TEST(ThreadClass, FusionPoolLeavesACpu) {
  EXPECT_EQ(fusion_pool_threads(0, 1), 1);
  EXPECT_EQ(fusion_pool_threads(0, 2), 1);
  EXPECT_EQ(fusion_pool_threads(0, 8), 7);
  EXPECT_EQ(fusion_pool_threads(3, 2), 3) << "an explicit size is honoured";
}

TEST(ThreadClass, NiceAndAffinityApplyToTheCallingThreadOnly) {
  const int main_nice = ::getpriority(PRIO_PROCESS, static_cast<id_t>(::gettid()));
  std::string warn, desc;
  int nice = -100;
  std::thread t([&] {
    warn = apply_thread_class({"fusion", 0, 7, {0}});
    nice = ::getpriority(PRIO_PROCESS, static_cast<id_t>(::gettid()));
    desc = describe_current_thread();
  });
  t.join();
  EXPECT_EQ(warn, "");
  EXPECT_EQ(nice, 7);
  EXPECT_EQ(desc, "SCHED_OTHER nice 7 cpus 0");
  EXPECT_EQ(::getpriority(PRIO_PROCESS, static_cast<id_t>(::gettid())), main_nice);
}

TEST(ThreadClass, FifoWhereAllowedElseANamedFallback) {
  std::string warn, desc;
  std::thread t([&] {
    warn = apply_thread_class({"can", 11, 0, {}});
    desc = describe_current_thread();
  });
  t.join();
  if (warn.empty()) {
    EXPECT_EQ(desc.rfind("SCHED_FIFO 11 cpus ", 0), 0u) << desc;
  } else {
    EXPECT_EQ(warn, "can thread: SCHED_FIFO 11 not allowed, nice 0");
    EXPECT_EQ(desc.rfind("SCHED_OTHER nice 0", 0), 0u) << desc;
  }
  // A thread created by a FIFO thread inherits FIFO; a SCHED_OTHER class takes it back out.
  std::thread u([&] {
    (void)apply_thread_class({"loop", 10, 0, {}});
    std::thread v([&] {
      warn = apply_thread_class({"fusion", 0, 3, {}});
      desc = describe_current_thread();
    });
    v.join();
  });
  u.join();
  EXPECT_EQ(desc.rfind("SCHED_OTHER nice 3", 0), 0u) << desc;
}

TEST(ThreadClass, CpusOutsideTheProcessAreNamed) {
  std::string warn;
  std::thread t([&] { warn = apply_thread_class({"loop", 0, 0, {0, 1000}}); });
  t.join();
  EXPECT_EQ(warn, "loop thread: CPU 1000 not available to this process");
}

}  // namespace
}  // namespace msvs
