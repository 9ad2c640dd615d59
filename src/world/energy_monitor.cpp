#include "world/energy_monitor.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "toonfem/world/world.hpp"

namespace toonfem {
namespace {

/// Whether anything besides gravity, static obstacles and the body's own elasticity acted on
/// body b in the world's last step; touched[b] says whether one of its contact events did (another
/// body, a moving obstacle, a push out of a start inside an obstacle).
bool fed(const World& world, Index b, const std::vector<char>& touched) {
  const Body& body = world.body(b);
  if (body.drag) return true;
  if (std::any_of(body.control_strain.begin(), body.control_strain.end(), [](const Vec6& xi) { return !xi.isZero(0); }))
    return true;
  if (body.squash_state.phase != SquashPhase::free || body.squash_state.guard) return true;
  return touched[b] != 0;
}

/// Per body: whether a contact event of the last step could have fed it (one pass over the events:
/// asked per body, a 1000-ball pile read every event for every body).
void touched_by_sources(const World& world, std::vector<char>& touched) {
  touched.assign(static_cast<std::size_t>(world.num_bodies()), 0);
  const auto mark = [&](Index b) {
    if (b >= 0 && b < world.num_bodies()) touched[b] = 1;
  };
  for (const ContactEvent& ev : world.contacts()) {
    bool source = ev.other_body >= 0 || ev.separating;
    for (const Obstacle& o : world.obstacles())
      if (!source && o.name == ev.obstacle && o.motion.moving()) source = true;
    if (!source) continue;
    mark(ev.body);
    mark(ev.other_body);
  }
}

}  // namespace

std::optional<StepStatus> EnergyMonitor::observe(const World& world) {
  const Index nb = world.num_bodies();
  watch_.resize(nb);
  const Vec3 g = world.settings().gravity;
  std::optional<StepStatus> out;
  touched_by_sources(world, touched_);
  for (Index b = 0; b < nb; ++b) {
    const Body& body = world.body(b);
    Watch& w = watch_[b];
    if (w.nodes != body.num_nodes()) w = Watch{.nodes = body.num_nodes()};
    if (world.asleep(b)) {  // not stepped: its energy cannot change; a new window once it wakes
      w.started = false;
      continue;
    }
    // Positions are kept only while user forces act (most bodies have none); a force set since the
    // last step, whose work is then unknown, makes the window's energy unjudged.
    const bool pushed = !body.user_force.isZero(0);
    if (w.started) {
      if (pushed && w.x_last.size() == body.x.size()) w.work += body.user_force.dot(body.x - w.x_last);
      else if (pushed) w.source = true;
      w.source = w.source || fed(world, b, touched_);
      ++w.steps;
    }
    if (pushed) w.x_last = body.x;
    else w.x_last.resize(0);
    if (w.started && w.steps < kWindow) continue;
    const Real kinetic = body.kinetic_energy(), elastic = body.elastic_energy();
    const Real E = kinetic + elastic + body.gravity_potential(g);
    const Real scale = std::abs(kinetic) + std::abs(elastic) + body.rest().total_mass * g.norm() * body.bounds().sizes().norm();
    if (w.started && !w.source && std::isfinite(E)) {
      const Real growth = E - w.energy - w.work;
      if (growth > kTolerance * std::max(scale, w.scale) + 1e-6 && !out) {
        char text[160];
        std::snprintf(text, sizeof text, "' gained %.3g J over the last %d steps without an external source", growth, w.steps);
        out = StepStatus{StepCode::energy_growth, b, "body '" + body.name() + text};
      }
    }
    w.started = true;
    w.source = false;
    w.energy = E;
    w.scale = scale;
    w.work = 0;
    w.steps = 0;
  }
  return out;
}

}  // namespace toonfem
