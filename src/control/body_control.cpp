// The control phase of a world step for one body (control/body_control.hpp).
#include "toonfem/control/body_control.hpp"

#include "toonfem/control/anticipation.hpp"
#include "toonfem/control/follow_through.hpp"
#include "toonfem/control/goal_shapes.hpp"
#include "toonfem/control/squash.hpp"
#include "toonfem/control/stretch.hpp"
#include "toonfem/world/body.hpp"
#include "toonfem/world/world.hpp"

namespace toonfem {

void update_body_control(World& world, Index b, Real h, VecX& f_momentum) {
  Body& body = world.body(b);
  if (!body.squash_stretch && body.goals.empty()) return;  // the user's control strain stays
  if (body.squash_stretch) {
    const SquashStretchSettings& p = *body.squash_stretch;
    // Last step's new contacts of this body are the squash's trigger (an impact begins a
    // contact; one that persists — resting, jostling in a pile — does not squash again, but
    // keeps its energy guard); squash overrides anticipation, which overrides stretch.
    const SquashInput in{h, world.settings().gravity, squash_contacts(world, b)};
    if (update_squash(p, body.squash_timing, in, body, body.squash_state, f_momentum)) {
      body.stretch_state.initialised = false;  // the stretch starts afresh from the outgoing velocity
    } else {
      update_stretch(p, h, body, body.stretch_state);
      update_anticipation(p, world, b, body, body.squash_state);
    }
    add_control_strains(body.control_strain, update_follow_through(p, h, body, body.follow_through_state),
                        body.rest().num_tets());
  } else {
    body.control_strain.clear();
  }
  add_control_strains(body.control_strain, goal_strain(body.goals, body.rest(), world.time() + h), body.rest().num_tets());
}

}  // namespace toonfem
