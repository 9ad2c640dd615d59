// Velocity-driven stretch (DESIGN §4, paper §4.2): a moving body is stretched along its velocity,
// volume preserving, through a control strain that every step brings into each element's frame.
#pragma once

#include "toonfem/control/squash_stretch_settings.hpp"
#include "toonfem/math/types.hpp"

namespace toonfem {

class Body;

/// (17)(18) vα = max(|v| − α, 0), s = (vα sm sc + 1) / (vα sc + 1): 1 at rest, → sm with speed.
Real stretch_factor(const SquashStretchSettings& settings, Real speed);

/// (19) S = Rvᵀ diag(s, 1/√s, 1/√s) Rv with Rv turning the unit direction d onto the first axis:
/// s along d, 1/√s across it, det S = 1.
Mat3 stretch_matrix(const Vec3& direction, Real s);

/// Sets the body's control strain to the world-space stretch S in every element's frame:
/// ξc,e = sym(Reᵀ S Re) − I with the solver's element rotations (Rg under GRS).
void set_control_stretch(Body& body, const Mat3& S);

/// Per-body state of the stretch controller.
struct StretchState {
  Vec3 smoothed_velocity = Vec3::Zero();  ///< centre-of-mass velocity, low-passed, m/s
  Real stretch = 1;                        ///< s of (18) in the last step
  bool initialised = false;
};

/// Time constant of the velocity smoothing that keeps the stretch from popping, s.
inline constexpr Real kStretchSmoothing = 0.05;

/// Updates the state from the body's velocity and sets its control strain: ξc,e = sym(Reᵀ S Re) − I
/// with the solver's element rotations (Rg under GRS).
void update_stretch(const SquashStretchSettings& settings, Real h, Body& body, StretchState& state);

}  // namespace toonfem
