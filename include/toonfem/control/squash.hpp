// The squash on impact (DESIGN §4: the paper leaves it undescribed; this follows the design's
// specification after Chenney et al. 2002). A squashable contact whose centre-of-mass approach
// along its normal is faster than αq starts a squash: compress (ramp the squash to q while the
// centre of mass's normal velocity is driven to zero), hold, release (ease back to no squash; the
// centre of mass leaves with at most e·vn). During a squash the control strain is
// Ssq = Rnᵀ diag(q, 1/√q, 1/√q) Rn, first axis along the squash axis, and momentum control forces
// (uniform mᵢ Δv / h, and mᵢ (Δω × rᵢ) / h to hold the spin) move the body as a whole without
// deforming it.
//
// Energy: the impact speed vn is the centre of mass's approach along the normal (relative to the
// obstacle's surface, or the other body's centre), measured at the start of the step the contact
// began — not the fastest node's, which spin and ringing raise. The release drives the centre to
// e·vn, never more, and an energy guard runs from the impact until the body leaves the contact:
// the centre of mass's kinetic energy (in the obstacle's frame) may not exceed what it came with,
// its normal part scaled by e², plus gravity's work since the impact. The elastic rebound of the
// squash and of the contact, which used to add to e·vn after the release (a rubbery ball bounced
// higher every time), is taken out of the outgoing normal velocity.
//
// Several squashable contacts at once squash along the axis they share: the principal axis of the
// impulse-weighted tensor Σ λ n nᵀ (signed normals would cancel for a ball between two walls).
// Contacts on both sides of that axis (Σ λ n small against Σ λ) squash without a controlled
// rebound: the ball is pressed, not bounced.
#pragma once

#include <string>
#include <vector>

#include "toonfem/control/squash_stretch_settings.hpp"
#include "toonfem/math/types.hpp"

namespace toonfem {

class Body;
class World;
struct ContactEvent;

/// anticipate: free, but squashing ahead of a predicted impact (control/anticipation.hpp).
enum class SquashPhase { free, anticipate, compress, hold, release };
const char* to_string(SquashPhase phase);

/// Phase durations, s: 3 + 1 + 6 frames at 60 Hz. Scenes set them as squash_stretch's
/// compress_time, hold_time and release_time.
struct SquashTiming {
  Real compress = 0.05;    ///< s, > 0
  Real hold = 1.0 / 60;    ///< s, ≥ 0
  Real release = 0.1;      ///< s, > 0
};

Status validate(const SquashTiming& timing);

/// The durations times the settings' timing factor (squash_stretch.timing).
SquashTiming scaled(const SquashTiming& timing, Real factor);

/// u² (3 − 2u) on u clamped to [0, 1]: the phases' ease.
Real smoothstep(Real u);

/// q = (vn' qm qc + 1) / (vn' qc + 1), vn' = vn − αq (≥ 0): 1 at the threshold, → qm with speed.
Real squash_factor(const SquashStretchSettings& settings, Real approach_speed);

/// One contact of a body as the squash controller sees it (from a ContactEvent of last step).
struct SquashContact {
  std::string with;                          ///< obstacle or other body's name
  Vec3 normal = Vec3::UnitY();               ///< unit, towards the body
  Real weight = 0;                           ///< its normal impulse λ, N·s (> 0)
  Vec3 surface_velocity = Vec3::Zero();      ///< of the obstacle at the contact, or of the other body's centre, m/s
  bool begins = false;                       ///< the contact began last step (an impact; persisting ones do not squash)
  bool obstacle = true;                      ///< an obstacle (false: another body)
};

struct SquashInput {
  Real h = 1.0 / 60;                         ///< s
  Vec3 gravity = Vec3::Zero();               ///< m/s², for the energy guard's gravity work
  std::vector<SquashContact> contacts;       ///< last step's contacts of the body (any stage but end)
};

/// The squash controller's view of body b's contacts in the world's last step.
std::vector<SquashContact> squash_contacts(const World& world, Index b);

struct SquashState {
  SquashPhase phase = SquashPhase::free;
  Real time_in_phase = 0;          ///< s
  Real target = 1;                 ///< q of this squash
  Real current = 1;                ///< the squash applied this step (1 = none)
  Real start = 1;                  ///< the factor the compression starts from (an anticipation's, else 1)
  Vec3 normal = Vec3::UnitY();     ///< squash axis, unit (one-sided: pointing away from the contacts)
  Real impact_speed = 0;           ///< normal approach speed of the centre of mass, m/s
  Vec3 spin = Vec3::Zero();        ///< angular velocity held during the squash, rad/s
  bool control_rebound = true;     ///< drive the centre's normal velocity (one-sided obstacle impacts)
  // The energy guard (from the impact until the body leaves the squashing contacts).
  bool guard = false;              ///< active
  Real budget = 0;                 ///< allowed kinetic energy of the centre of mass in the contact frame, J
  Vec3 frame_velocity = Vec3::Zero();  ///< the obstacle's surface velocity at the impact, m/s
  Vec3 impact_center = Vec3::Zero();   ///< centre of mass at the start of the impact step, m
  // Last call's centre of mass, for the impact (the contact began during the step after it).
  bool has_previous = false;
  Vec3 previous_center = Vec3::Zero(), previous_velocity = Vec3::Zero();
};

/// One step of the squash controller for a body. Contacts with names in settings.squash_with
/// squash. Sets the body's control strain while a squash runs (returns false when the body is
/// free, so the stretch controller may run) and adds the momentum control forces to f_control.
bool update_squash(const SquashStretchSettings& settings, const SquashTiming& timing, const SquashInput& input, Body& body,
                   SquashState& state, VecX& f_control);

/// The same from contact events (static obstacles, no gravity work in the guard): the first
/// interface, kept for callers that drive the controller themselves.
bool update_squash(const SquashStretchSettings& settings, const SquashTiming& timing, Real h,
                   const std::vector<ContactEvent>& events, Body& body, SquashState& state, VecX& f_control);

}  // namespace toonfem
