// Energy that grows without a source (StepCode::energy_growth): the check behind "it never
// explodes" that the step can make on itself.
//
// Every kWindow steps each body's energy E = kinetic + elastic + gravitational potential is
// compared with the window's start, less the work its user forces did (f · Δx). A window in which
// anything else could feed the body — a drag, control strain or a squash's momentum control, a
// contact with a moving obstacle or another body — is not judged. Implicit Euler and the
// contact constraints only ever take energy out, so E rising by more than kTolerance of the
// body's energy scale (its energies plus M |g| times its size, which covers the position
// corrections of contacts) means the integration itself is adding energy: an unstable spring,
// a solver that does not converge, a rotation feedback. It is reported, not stopped.
// The elastic energy costs about one force evaluation, hence the window.
#pragma once

#include <optional>
#include <vector>

#include "toonfem/math/types.hpp"

namespace toonfem {

class World;
struct StepStatus;

class EnergyMonitor {
 public:
  static constexpr int kWindow = 10;       ///< steps per check
  static constexpr Real kTolerance = 0.02; ///< of the energy scale

  /// Called at the end of every step; the status of a body whose energy grew, if one did.
  std::optional<StepStatus> observe(const World& world);

 private:
  struct Watch {
    bool started = false;
    bool source = false;     // something could feed the body within this window
    Real energy = 0;         // E at the window's start, J
    Real scale = 0;          // its energy scale, J
    Real work = 0;           // of the user forces since, J
    Index nodes = -1;        // of the body watched
    VecX x_last;             // positions at the last step's end while user forces act (else empty), for their work
    int steps = 0;
  };
  std::vector<Watch> watch_;
  std::vector<char> touched_;  // per body: fed by a contact in the last step (scratch)
};

}  // namespace toonfem
