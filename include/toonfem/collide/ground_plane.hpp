// The infinite plane obstacle {p : n·p = offset} with Coulomb friction. Node-level response at the
// velocity level with position correction: a node whose predicted position x + h v lies below the
// plane gets the normal velocity that lands it on the plane, its tangential velocity reduced by
// μ times the normal velocity change (Coulomb, clamped at sticking), and leaves the step with
// normal velocity zero (or −e·vn with restitution e) so the position correction adds no energy.
#pragma once

#include <string>
#include <vector>

#include "toonfem/math/result.hpp"
#include "toonfem/math/types.hpp"

namespace toonfem {

struct GroundPlane {
  std::string name = "ground";
  Vec3 normal = Vec3::UnitY();  ///< unit normal pointing out of the solid half-space
  Real offset = 0;              ///< m: the plane is n·p = offset
  Real friction = 0.5;          ///< Coulomb coefficient μ ≥ 0
  Real restitution = 0;         ///< per-node restitution e in [0, 1] (bodies bounce elastically anyway)
};

Status validate(const GroundPlane& plane);

/// One body's contact with one obstacle during one step (aggregated over its nodes).
struct ContactEvent {
  Index body = -1;
  std::string obstacle;           ///< obstacle name
  Vec3 point = Vec3::Zero();      ///< mean of the contacting nodes, m
  Vec3 normal = Vec3::UnitY();    ///< unit, from the obstacle towards the body
  Real approach_speed = 0;        ///< largest normal approach speed of a contacting node, m/s (≥ 0)
  Real impulse = 0;               ///< total normal impulse applied, N·s
  Index nodes = 0;                ///< contacting nodes
  Real max_penetration = 0;       ///< deepest predicted penetration resolved, m
};

/// Resolves node contacts of one body against the plane for the step's predicted positions.
/// v_solve: velocities from the solve, in: used for positions (x += h v_move); v_keep: what the
/// body carries into the next step. Returns true and fills event if any node touched.
bool resolve_plane_contact(const GroundPlane& plane, const VecX& x, const VecX& mass, Real h, VecX& v_move,
                           VecX& v_keep, ContactEvent& event);

/// Deepest penetration of any node below the plane at positions x, m (0 if none).
Real plane_penetration(const GroundPlane& plane, const VecX& x);

}  // namespace toonfem
