// Anticipation (docs/model.md "Anticipation"): a body that is about to hit something it squashes
// on starts squashing before it touches, along its approach, as an animator leads an impact.
//
// The impact is predicted ballistically: the centre of mass moves as c(τ) = c + v τ + ½ g τ² and
// the body translates rigidly with it, its current shape carried along. It touches an obstacle
// when the obstacle's signed distance to c(τ) falls to the body's support along the obstacle's
// normal, maxᵢ (−n)·(xᵢ − c) (exact for a plane), and another body when |c(τ) − cⱼ(τ)| falls to
// that body's bounding radius plus the same support (both fall under gravity, so their relative
// motion is linear). The earliest such τ within the lead is the predicted time of impact.
#pragma once

#include <string>
#include <vector>

#include "toonfem/control/squash.hpp"
#include "toonfem/control/squash_stretch_settings.hpp"
#include "toonfem/math/types.hpp"

namespace toonfem {

class Body;
class World;

struct ImpactPrediction {
  bool found = false;
  Real time = 0;                      ///< τ, s from now
  std::string with;                   ///< the obstacle or body hit
  Vec3 normal = Vec3::UnitY();        ///< of the surface hit, unit, towards the body
  Vec3 approach = Vec3::Zero();       ///< the centre's velocity at impact relative to the surface, m/s
  Real approach_speed = 0;            ///< −n · approach, m/s (> 0: approaching)
};

/// The first impact of body b within `horizon` seconds with one of `with` (obstacle or body
/// names), from the world's state at the start of the step.
ImpactPrediction predict_impact(const World& world, Index b, const std::vector<std::string>& with, Real horizon);

/// The anticipation's squash factor along the approach for a predicted impact, given the stretch s
/// the body has now: with u = smoothstep(1 − τ / lead) and a = 1 − share (1 − q(vn)) (q the impact's
/// squash factor, exaggerated), 1 + u (a − 1) + (1 − u)(s − 1); 0 when the impact does not call for
/// an anticipation (none within the lead, or an approach slower than the squash threshold).
Real anticipation_factor(const SquashStretchSettings& settings, const ImpactPrediction& impact, Real stretch);

/// One step of the anticipation for a free body (after its stretch): predicts the impact with the
/// body's squash_with and, within the lead (anticipation × timing), sets the control strain of the
/// factor above along the approach direction, and the state's phase to anticipate (its current to
/// the factor, which the compression then starts from). Returns whether it anticipates.
bool update_anticipation(const SquashStretchSettings& settings, const World& world, Index b, Body& body, SquashState& state);

}  // namespace toonfem
