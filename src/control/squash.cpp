// The squash controller (control/squash.hpp): trigger from last step's contacts, the phases, the
// control strain along the squash axis, momentum control and the energy guard.
#include "toonfem/control/squash.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "toonfem/collide/contact_event.hpp"
#include "toonfem/control/deformation_control.hpp"
#include "toonfem/control/stretch.hpp"
#include "toonfem/math/mass_properties.hpp"
#include "toonfem/world/body.hpp"
#include "toonfem/world/world.hpp"

namespace toonfem {

const char* to_string(SquashPhase phase) {
  switch (phase) {
    case SquashPhase::free: return "free";
    case SquashPhase::anticipate: return "anticipate";
    case SquashPhase::compress: return "compress";
    case SquashPhase::hold: return "hold";
    case SquashPhase::release: return "release";
  }
  return "?";
}

Status validate(const SquashTiming& t) {
  const auto bad = [](const char* field, const char* rule, Real v) {
    return Error{std::string(rule) + " (got " + std::to_string(v) + ")", "", 0, field};
  };
  if (!(t.compress > 0) || !std::isfinite(t.compress) || t.compress > 60) return bad("compress_time", "must be in (0, 60] s", t.compress);
  if (!(t.hold >= 0) || !std::isfinite(t.hold) || t.hold > 60) return bad("hold_time", "must be in [0, 60] s", t.hold);
  if (!(t.release > 0) || !std::isfinite(t.release) || t.release > 60) return bad("release_time", "must be in (0, 60] s", t.release);
  return Ok{};
}

SquashTiming scaled(const SquashTiming& t, Real factor) { return {t.compress * factor, t.hold * factor, t.release * factor}; }

Real squash_factor(const SquashStretchSettings& p, Real vn) {
  const Real v = std::max<Real>(vn - p.squash_threshold, 0);
  return (v * exaggerated_min_squash(p) * p.squash_rate + 1) / (v * p.squash_rate + 1);  // qm exaggerated
}

namespace {

/// What the squash reads of a contact event (the surface velocity is the caller's to add).
SquashContact squash_contact(const ContactEvent& ev) {
  SquashContact k;
  k.with = ev.obstacle;
  k.normal = ev.normal;
  k.weight = ev.impulse;
  k.begins = ev.stage == ContactStage::begin;
  k.obstacle = ev.other_body < 0;
  return k;
}

}  // namespace

std::vector<SquashContact> squash_contacts(const World& world, Index b) {
  std::vector<SquashContact> out;
  const Real h = world.settings().time_step, t = world.time();
  for (const ContactEvent& ev : world.contacts()) {
    if (ev.body != b || ev.stage == ContactStage::end) continue;
    SquashContact k = squash_contact(ev);
    if (!k.obstacle) {
      k.surface_velocity = world.body(ev.other_body).com_velocity();
    } else {
      // The obstacle's velocity at the contact over last step [t − h, t] (kinematic obstacles).
      for (const Obstacle& o : world.obstacles())
        if (o.name == ev.obstacle && o.motion.moving()) {
          const Pose before = o.pose_at(t - h), now = o.pose_at(t);
          k.surface_velocity = (now.apply(before.inverse(ev.point)) - ev.point) / h;
        }
    }
    out.push_back(std::move(k));
  }
  return out;
}

Real smoothstep(Real u) {
  u = std::clamp<Real>(u, 0, 1);
  return u * u * (3 - 2 * u);
}

namespace {

/// Angular velocity of the body about its centre of mass, from its angular momentum.
Vec3 angular_velocity(const Body& body) { return rigid_motion(body.rest().mass, body.x, body.v).spin; }

bool squashes_with(const SquashStretchSettings& p, const std::string& name) {
  return std::find(p.squash_with.begin(), p.squash_with.end(), name) != p.squash_with.end();
}

/// Starts (or restarts) a squash from the impacts among `contacts`; false if none is fast enough.
bool start_squash(const SquashStretchSettings& p, const std::vector<SquashContact>& contacts, const Body& body,
                  Vec3 c_in, Vec3 v_in, SquashState& st) {
  // The shared axis: principal axis of Σ λ n nᵀ over the impacts faster than αq.
  Mat3 T = Mat3::Zero();
  Vec3 d = Vec3::Zero(), vs = Vec3::Zero();
  Real wsum = 0;
  bool obstacle = false;
  std::vector<const SquashContact*> impacts;
  for (const SquashContact& k : contacts) {
    if (!k.begins || !squashes_with(p, k.with)) continue;
    const Real vn = -k.normal.dot(v_in - k.surface_velocity);  // the centre's approach along this normal
    if (vn <= p.squash_threshold) continue;
    const Real w = std::max<Real>(k.weight, 1e-12);
    T += w * k.normal * k.normal.transpose();
    d += w * k.normal;
    vs += w * k.surface_velocity;
    wsum += w;
    obstacle = obstacle || k.obstacle;
    impacts.push_back(&k);
  }
  if (impacts.empty()) return false;
  Eigen::SelfAdjointEigenSolver<Mat3> eig(T);
  Vec3 axis = eig.eigenvectors().col(2);  // largest eigenvalue last
  const bool two_sided = d.norm() < 0.5 * wsum;
  if (axis.dot(d) < 0) axis = -axis;
  vs /= wsum;
  // The moment the body came with: the start of the step the contact began, or its end if the
  // centre was still approaching faster then (a stretched body reaches the ground early in the
  // step and falls on under gravity): the larger normal approach, so that gravity's work after it
  // is not counted as what the body came with.
  const Vec3 c_now = body.center_of_mass(), v_now = body.com_velocity();
  if (!two_sided && -axis.dot(v_now - vs) > -axis.dot(v_in - vs)) {
    c_in = c_now;
    v_in = v_now;
  }
  Real vn = 0;
  if (two_sided) {
    for (const SquashContact* k : impacts)
      vn = std::max(vn, -k->normal.dot(v_in - k->surface_velocity) * std::abs(k->normal.dot(axis)));
  } else {
    vn = -axis.dot(v_in - vs);
  }
  if (!(vn > p.squash_threshold)) return false;
  st.phase = SquashPhase::compress;
  st.time_in_phase = 0;
  st.normal = axis;
  st.impact_speed = vn;
  st.target = squash_factor(p, vn);
  // Against an obstacle on one side the squash controls the rebound (the obstacle stops the body);
  // against another body the contact impulses already part them, and a controlled rebound on top
  // would add e × the impact speed every time (a squashable pile throws its balls out of the box);
  // pressed from both sides there is nothing to bounce off.
  st.control_rebound = obstacle && !two_sided;
  st.spin = angular_velocity(body);
  st.guard = st.control_rebound;
  st.frame_velocity = vs;
  st.impact_center = c_in;
  const Real M = body.rest().total_mass;
  const Vec3 w_in = v_in - vs;
  // What the centre may leave with: its tangential energy and e² of its normal energy.
  st.budget = 0.5 * M * (w_in.squaredNorm() - (1 - p.restitution * p.restitution) * vn * vn);
  return true;
}

}  // namespace

bool update_squash(const SquashStretchSettings& p, const SquashTiming& keyed_timing, const SquashInput& in, Body& body,
                   SquashState& st, VecX& f) {
  const Real h = in.h;
  const SquashTiming timing = scaled(keyed_timing, p.timing);
  // An anticipation (decided afresh every step, after this) hands its squash to the compression.
  const bool anticipated = st.phase == SquashPhase::anticipate;
  if (anticipated) st.phase = SquashPhase::free;
  const Vec3 c = body.center_of_mass();
  const Vec3 vc = body.com_velocity();
  const Real M = body.rest().total_mass;
  const Vec3 c_in = st.has_previous ? st.previous_center : c;
  const Vec3 v_in = st.has_previous ? st.previous_velocity : vc;
  st.previous_center = c;
  st.previous_velocity = vc;
  st.has_previous = true;
  bool touching = false;
  for (const SquashContact& k : in.contacts) touching = touching || squashes_with(p, k.with);
  // A new impact starts (or, after the compression, restarts) a squash.
  if (st.phase != SquashPhase::compress && start_squash(p, in.contacts, body, c_in, v_in, st))
    st.start = anticipated ? st.current : 1;
  // The guard ends when the body has left the squashing contacts after its squash, or a grace
  // time after the release (a body resting or pushed along the ground is no longer bouncing).
  if (st.guard && st.phase == SquashPhase::free) {
    st.time_in_phase += h;
    if (!touching || st.time_in_phase > std::max<Real>(0.1, timing.release)) st.guard = false;
  }
  if (st.phase == SquashPhase::free && !st.guard) {
    st.current = 1;
    return false;
  }
  // Normal velocity of the centre relative to the contact frame, and the most the guard allows:
  // ½ M (u² + |w_t|²) ≤ budget + gravity's work since the impact.
  const Vec3 w = vc - st.frame_velocity;
  const Real un = st.normal.dot(w);
  const Real work = M * in.gravity.dot(c - st.impact_center);
  const Real u_max = std::sqrt(std::max<Real>(0, 2 * (st.budget + work) / M - (w - un * st.normal).squaredNorm()));
  if (st.phase == SquashPhase::free) {  // guard only, after the release
    st.current = 1;
    if (un > u_max) {
      const Real dvn = u_max - un;
      for (Index i = 0; i < body.num_nodes(); ++i) node(f, i) += (body.rest().mass[i] / h) * dvn * st.normal;
    }
    return false;
  }
  st.time_in_phase += h;
  Real outgoing = 0;  // normal velocity the centre of mass is driven to, relative to the frame, m/s (> 0: away)
  switch (st.phase) {
    case SquashPhase::compress:
      st.current = st.start + (st.target - st.start) * smoothstep(st.time_in_phase / timing.compress);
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
      outgoing = std::min(p.restitution * st.impact_speed, u_max);  // at most e·vn, and within the energy
      if (st.time_in_phase >= timing.release) {
        st.phase = SquashPhase::free;
        st.time_in_phase = 0;
        st.current = 1;
      }
      break;
    case SquashPhase::free:
    case SquashPhase::anticipate: break;
  }
  // Control strain: the squash along the axis, in every element's frame.
  set_control_stretch(body, stretch_matrix(st.normal, st.current));
  // Momentum control: uniform forces for the normal velocity, and the held spin.
  const Real dvn = st.control_rebound ? outgoing - un : 0.0;
  const Vec3 dw = p.hold_spin ? Vec3(st.spin - angular_velocity(body)) : Vec3::Zero();
  for (Index i = 0; i < body.num_nodes(); ++i) {
    const Real m = body.rest().mass[i];
    node(f, i) += (m / h) * (dvn * st.normal + dw.cross(Vec3(node(body.x, i) - c)));
  }
  return true;
}

bool update_squash(const SquashStretchSettings& p, const SquashTiming& timing, Real h, const std::vector<ContactEvent>& events,
                   Body& body, SquashState& st, VecX& f) {
  SquashInput in;
  in.h = h;
  for (const ContactEvent& ev : events)
    if (ev.stage != ContactStage::end) in.contacts.push_back(squash_contact(ev));
  return update_squash(p, timing, in, body, st, f);
}

}  // namespace toonfem
