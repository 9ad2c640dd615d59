// The infinite plane obstacle {p : n·p = offset} with Coulomb friction. A node whose predicted
// position x + h v lies below the plane becomes a velocity constraint of the implicit solve: its
// normal velocity is prescribed so that it lands on the plane (World::step re-solves with the
// constraints; see solve/constraints.hpp for why the constraint must be inside the solve). Then
// its tangential velocity is reduced by μ times the constraint's normal impulse per unit mass
// (Coulomb, clamped at sticking), and it leaves the step with normal velocity zero (or −e·vn with
// restitution e), so the landing adds no energy.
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

/// A node predicted below the plane this step.
struct PlaneContact {
  Index node = -1;
  Real depth = 0;        ///< predicted penetration, m
  Real approach = 0;     ///< −n·v of the unconstrained solve, m/s
  Real landing = 0;      ///< n·v that puts the node on the plane, m/s
};

/// Nodes of x whose predicted positions x + h v lie below the plane.
std::vector<PlaneContact> find_plane_contacts(const GroundPlane& plane, const VecX& x, const VecX& v, Real h);

/// Deepest penetration of any node below the plane at positions x, m (0 if none).
Real plane_penetration(const GroundPlane& plane, const VecX& x);

}  // namespace toonfem
