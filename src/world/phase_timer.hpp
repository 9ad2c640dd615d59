// Adds the wall time of a scope to a StepProfile column, ms.
#pragma once

#include <chrono>

namespace toonfem {

class PhaseTimer {
 public:
  explicit PhaseTimer(double& out) : out_(out), start_(std::chrono::steady_clock::now()) {}
  ~PhaseTimer() { out_ += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start_).count(); }
  PhaseTimer(const PhaseTimer&) = delete;
  PhaseTimer& operator=(const PhaseTimer&) = delete;

 private:
  double& out_;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace toonfem
