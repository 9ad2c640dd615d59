#include "toonfem/control/stretch.hpp"

#include <cmath>

#include "toonfem/control/deformation_control.hpp"
#include "toonfem/math/rotation.hpp"
#include "toonfem/world/body.hpp"

namespace toonfem {

Real stretch_factor(const SquashStretchSettings& p, Real speed) {
  const Real va = std::max<Real>(speed - p.stretch_threshold, 0);                          // (17)
  return (va * exaggerated_max_stretch(p) * p.stretch_rate + 1) / (va * p.stretch_rate + 1);  // (18), sm exaggerated
}

Mat3 stretch_matrix(const Vec3& d, Real s) {
  const Mat3 Rv = rotation_between(d.normalized(), Vec3::UnitX());                         // d ↦ e1
  return Rv.transpose() * Vec3(s, 1 / std::sqrt(s), 1 / std::sqrt(s)).asDiagonal() * Rv;  // (19)
}

void update_stretch(const SquashStretchSettings& p, Real h, Body& body, StretchState& st) {
  const Vec3 v = body.com_velocity();
  if (!st.initialised) {
    st.smoothed_velocity = v;
    st.initialised = true;
  } else {
    const Real a = h / (kStretchSmoothing + h);
    st.smoothed_velocity += a * (v - st.smoothed_velocity);
  }
  const Real speed = st.smoothed_velocity.norm();
  st.stretch = stretch_factor(p, speed);
  if (st.stretch == 1) {
    body.control_strain.clear();  // exactly plain FEM at rest
    return;
  }
  set_control_stretch(body, stretch_matrix(st.smoothed_velocity / speed, st.stretch));
}

void set_control_stretch(Body& body, const Mat3& S) {
  const Index ne = body.rest().num_tets();
  body.control_strain.resize(ne);
  for (Index e = 0; e < ne; ++e) body.control_strain[e] = control_strain_from_world_stretch(S, body.solver().element_rotation(e));
}

}  // namespace toonfem
