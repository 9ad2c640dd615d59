// What a contact reports to the squash controller and to users (sounds, effects, game logic).
#pragma once

#include <string>
#include <vector>

#include "toonfem/math/types.hpp"

namespace toonfem {

enum class ContactStage { begin, persist, end };
const char* to_string(ContactStage stage);

/// One body's contact with one obstacle or one other body during one step (aggregated over its
/// nodes). A body–body contact is reported to both bodies, each with the other as `obstacle`.
struct ContactEvent {
  Index body = -1;
  std::string obstacle;           ///< obstacle name, or the other body's name
  Index other_body = -1;          ///< the other body's index for body–body contacts, else −1
  ContactStage stage = ContactStage::begin;  ///< begin: not touching last step; end: touched last step, not now
  Vec3 point = Vec3::Zero();      ///< mean of the contacting nodes, m
  Vec3 normal = Vec3::UnitY();    ///< unit, from the obstacle (or other body) towards the body
  Real approach_speed = 0;        ///< largest normal approach speed of a contacting node, m/s (≥ 0)
  Real impulse = 0;               ///< total normal impulse applied to the body, N·s
  Index nodes = 0;                ///< contacting nodes
  Real max_penetration = 0;       ///< deepest predicted penetration resolved, m
  /// Some node started the step more than the contact skin (0.1 mm) inside and was pushed out
  /// (a body started in the ground, or pressed in): the obstacle did work on the body.
  bool separating = false;
};

}  // namespace toonfem
