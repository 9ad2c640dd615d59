// The squash on impact (DESIGN §4: the paper leaves it undescribed; this follows the design's
// specification after Chenney et al. 2002). A squashable contact arriving faster than αq starts
// a squash: compress (ramp the squash to q while the centre of mass's normal velocity is driven
// to zero), hold, release (ease back to no squash; the centre of mass leaves with e·vn). During a
// squash the control strain is Ssq = Rnᵀ diag(q, 1/√q, 1/√q) Rn, first axis along the contact
// normal, and momentum control forces (uniform mᵢ Δv / h, and mᵢ (Δω × rᵢ) / h to hold the spin)
// move the body as a whole without deforming it.
#pragma once

#include <string>
#include <vector>

#include "toonfem/control/squash_stretch_settings.hpp"
#include "toonfem/math/types.hpp"

namespace toonfem {

class Body;
struct ContactEvent;

enum class SquashPhase { free, compress, hold, release };
const char* to_string(SquashPhase phase);

/// Phase durations, s: 3 + 1 + 6 frames at 60 Hz.
struct SquashTiming {
  Real compress = 0.05;
  Real hold = 1.0 / 60;
  Real release = 0.1;
};

/// q = (vn' qm qc + 1) / (vn' qc + 1), vn' = vn − αq (≥ 0): 1 at the threshold, → qm with speed.
Real squash_factor(const SquashStretchSettings& settings, Real approach_speed);

struct SquashState {
  SquashPhase phase = SquashPhase::free;
  Real time_in_phase = 0;          ///< s
  Real target = 1;                 ///< q of this squash
  Real current = 1;                ///< the squash applied this step (1 = none)
  Vec3 normal = Vec3::UnitY();     ///< combined contact normal, unit
  Real impact_speed = 0;           ///< normal approach speed of the centre of mass, m/s
  Vec3 spin = Vec3::Zero();        ///< angular velocity held during the squash, rad/s
  bool control_rebound = true;     ///< drive the centre's normal velocity (obstacle impacts; not body–body)
};

/// One step of the squash controller for a body. events: last step's contacts of this body;
/// obstacle names in settings.squash_with squash. Sets the body's control strain while a squash
/// runs (returns false when the body is free, so the stretch controller may run) and adds the
/// momentum control forces to f_control.
bool update_squash(const SquashStretchSettings& settings, const SquashTiming& timing, Real h,
                   const std::vector<ContactEvent>& events, Body& body, SquashState& state, VecX& f_control);

}  // namespace toonfem
