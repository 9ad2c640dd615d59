// Dragging a body by one node (the viewer's mouse, or a script): a damped spring from the node to
// a target, integrated implicitly and imposed as a velocity constraint of the body's solve.
//
// The spring pulls the whole body (k = stiffness_per_mass × M, M the body's mass; critical
// damping c = 2 ζ √(k M)). Its implicit Euler step for the grabbed node,
//   M v(n+1) = M v(n) + h (k (p − x(n) − h v(n+1)) − c v(n+1)),
//   v(n+1) = (M v(n) + h k (p − x(n))) / (M + h c + h² k),
// is stable for any k and h (it never overshoots the target by more than it started from), and
// the node's velocity enters the implicit solve as a prescribed velocity, so the rest of the body
// follows through its own implicit elasticity. (The first drag was an explicit force
// k (p − x) − c v at the node, k = 400 M: about 5 × past its stable limit at 60 Hz on a ball; a
// grabbed ball held still blew up within 7 steps.)
#pragma once

#include "toonfem/math/types.hpp"
#include "toonfem/solve/constraints.hpp"

namespace toonfem {

class Body;

struct NodeDrag {
  Index node = -1;                 ///< the grabbed node
  Vec3 target = Vec3::Zero();      ///< where it is pulled, m
  Real stiffness_per_mass = 400;   ///< k / M, 1/s² (> 0): 400 is the viewer's
  Real damping_ratio = 0.2;        ///< ζ, of the critical damping of M on k (≥ 0)
};

/// The grabbed node's velocity for the coming step of length h, m/s.
Vec3 drag_velocity(const NodeDrag& drag, const Body& body, Real h);

/// The body's drag as the solver's prescribed velocities (empty without a drag, or for a pinned
/// or out-of-range node).
std::vector<PrescribedVelocity> drag_constraints(const Body& body, Real h);

/// ½ k |p − x|², J: the spring's potential (for the energy check: a drag held still is
/// conservative, a moving target does work).
Real drag_potential(const NodeDrag& drag, const Body& body);

}  // namespace toonfem
