#include "toonfem/io/interrupt.hpp"

#include <atomic>
#include <csignal>
#include <cstring>

namespace toonfem::io {
namespace {

std::atomic<int> received{0};
static_assert(std::atomic<int>::is_always_lock_free, "the signal handler's store must be lock-free");

extern "C" void record_signal(int signo) { received.store(signo, std::memory_order_relaxed); }

}  // namespace

void install_interrupt_handlers() {
  struct sigaction sa {};
  sa.sa_handler = record_signal;
  sigemptyset(&sa.sa_mask);
  // SA_RESTART: file I/O inside libraries (libav*, libpng) is not cut short by the signal; the
  // loops that wait (poll on the gmsh pipe) see EINTR regardless and check the flag.
  sa.sa_flags = SA_RESTART | SA_RESETHAND;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

int interrupted() { return received.load(std::memory_order_relaxed); }

Error interrupted_error() {
  const int s = interrupted();
  return Error{std::string("interrupted by ") + (s == SIGINT ? "SIGINT" : s == SIGTERM ? "SIGTERM" : "a signal")};
}

int interrupted_exit_code() { return 128 + interrupted(); }

}  // namespace toonfem::io
