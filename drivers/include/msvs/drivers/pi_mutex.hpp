// A mutex with priority inheritance (POSIX PTHREAD_PRIO_INHERIT), for state a SCHED_FIFO thread
// shares with ordinary ones: the CAN worker's driver state (read by the operator, telemetry and
// bridge threads) and the simulated bus (read by the simulated camera). With a plain mutex, a
// SCHED_OTHER holder preempted by a loaded machine keeps the real-time CAN thread waiting for as long
// as the scheduler keeps the holder off the CPU (priority inversion); with inheritance the holder
// runs at the waiter's priority until it unlocks. std::mutex offers no protocol attribute, hence
// this wrapper. Lockable: std::lock_guard and std::unique_lock take it.
#pragma once

#include <pthread.h>

#include <cstdlib>

namespace msvs {

class PiMutex {
 public:
  PiMutex() {
    pthread_mutexattr_t a;
    pthread_mutexattr_init(&a);
    pthread_mutexattr_setprotocol(&a, PTHREAD_PRIO_INHERIT);
    pthread_mutex_init(&m_, &a);
    pthread_mutexattr_destroy(&a);
  }
  ~PiMutex() { pthread_mutex_destroy(&m_); }
  PiMutex(const PiMutex&) = delete;
  PiMutex& operator=(const PiMutex&) = delete;

  void lock() {
    if (pthread_mutex_lock(&m_) != 0) std::abort();  // only a corrupted mutex fails: not recoverable
  }
  bool try_lock() { return pthread_mutex_trylock(&m_) == 0; }
  void unlock() { pthread_mutex_unlock(&m_); }

 private:
  pthread_mutex_t m_;
};

}  // namespace msvs
