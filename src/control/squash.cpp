#include "toonfem/control/squash.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "toonfem/collide/contact_event.hpp"
#include "toonfem/control/deformation_control.hpp"
#include "toonfem/control/stretch.hpp"
#include "toonfem/math/mass_properties.hpp"
#include "toonfem/world/body.hpp"

namespace toonfem {

const char* to_string(SquashPhase phase) {
  switch (phase) {
    case SquashPhase::free: return "free";
    case SquashPhase::compress: return "compress";
    case SquashPhase::hold: return "hold";
    case SquashPhase::release: return "release";
  }
  return "?";
}

Real squash_factor(const SquashStretchSettings& p, Real vn) {
  const Real v = std::max<Real>(vn - p.squash_threshold, 0);
  return (v * p.min_squash * p.squash_rate + 1) / (v * p.squash_rate + 1);
}

namespace {

Real smoothstep(Real u) {
  u = std::clamp<Real>(u, 0, 1);
  return u * u * (3 - 2 * u);
}

/// Angular velocity of the body about its centre of mass, from its angular momentum.
Vec3 angular_velocity(const Body& body, const Vec3& c) {
  Vec3 L = Vec3::Zero();
  const Vec3 vc = body.com_velocity();
  for (Index i = 0; i < body.num_nodes(); ++i)
    L += body.rest().mass[i] * Vec3(node(body.x, i) - c).cross(Vec3(node(body.v, i) - vc));
  return inertia_about(body.rest().mass, body.x, c).completeOrthogonalDecomposition().solve(L);
}

bool squashes_with(const SquashStretchSettings& p, const std::string& name) {
  return std::find(p.squash_with.begin(), p.squash_with.end(), name) != p.squash_with.end();
}

}  // namespace

bool update_squash(const SquashStretchSettings& p, const SquashTiming& timing, Real h,
                   const std::vector<ContactEvent>& events, Body& body, SquashState& st, VecX& f) {
  const Vec3 c = body.center_of_mass();
  const Vec3 vc = body.com_velocity();
  // Trigger: squashable contacts arriving faster than αq; several
  // at once (a ball between two walls) combine their normals, weighted by approach speed.
  Vec3 normal_sum = Vec3::Zero();
  Real approach = 0;
  bool obstacle_impact = false;
  for (const ContactEvent& ev : events) {
    if (!squashes_with(p, ev.obstacle)) continue;
    const Real vn = ev.approach_speed;  // the contact's arriving normal speed (before it was stopped)
    if (vn <= p.squash_threshold) continue;
    normal_sum += vn * ev.normal;
    approach = std::max(approach, vn);
    obstacle_impact = obstacle_impact || ev.other_body < 0;
  }
  // A new impact starts (or, after the compression, restarts) a squash.
  if (approach > 0 && normal_sum.norm() > 0 && st.phase != SquashPhase::compress) {
    st.phase = SquashPhase::compress;
    st.time_in_phase = 0;
    st.normal = normal_sum.normalized();
    st.impact_speed = approach;
    st.target = squash_factor(p, approach);
    // Against an obstacle the squash controls the rebound (the obstacle stops the body); against
    // another body the contact impulses already part them, and a controlled rebound on top would
    // add e × the impact speed every time (a squashable pile throws its balls out of the box).
    st.control_rebound = obstacle_impact;
    st.spin = angular_velocity(body, c);
  }
  if (st.phase == SquashPhase::free) {
    st.current = 1;
    return false;
  }
  st.time_in_phase += h;
  Real outgoing = 0;  // normal velocity the centre of mass is driven to, m/s (> 0: away)
  switch (st.phase) {
    case SquashPhase::compress:
      st.current = 1 + (st.target - 1) * smoothstep(st.time_in_phase / timing.compress);
      if (st.time_in_phase >= timing.compress) {
        st.phase = timing.hold > 0 ? SquashPhase::hold : SquashPhase::release;
        st.time_in_phase = 0;
      }
      break;
    case SquashPhase::hold:
      st.current = st.target;
      if (st.time_in_phase >= timing.hold) {
        st.phase = SquashPhase::release;
        st.time_in_phase = 0;
      }
      break;
    case SquashPhase::release:
      st.current = st.target + (1 - st.target) * smoothstep(st.time_in_phase / timing.release);
      outgoing = p.restitution * st.impact_speed;
      if (st.time_in_phase >= timing.release) {
        st.phase = SquashPhase::free;
        st.current = 1;
      }
      break;
    case SquashPhase::free: break;
  }
  // Control strain: the squash along the normal, in every element's frame.
  const Mat3 S = stretch_matrix(st.normal, st.current);
  body.control_strain.resize(body.rest().num_tets());
  for (Index e = 0; e < body.rest().num_tets(); ++e)
    body.control_strain[e] = control_strain_from_world_stretch(S, body.solver().element_rotation(e));
  // Momentum control: uniform forces for the normal velocity, and the held spin.
  const Real dvn = st.control_rebound ? outgoing - st.normal.dot(vc) : 0.0;
  const Vec3 dw = p.hold_spin ? Vec3(st.spin - angular_velocity(body, c)) : Vec3::Zero();
  for (Index i = 0; i < body.num_nodes(); ++i) {
    const Real m = body.rest().mass[i];
    node(f, i) += (m / h) * (dvn * st.normal + dw.cross(Vec3(node(body.x, i) - c)));
  }
  return true;
}

}  // namespace toonfem
