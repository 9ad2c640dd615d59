// Per-body squash-and-stretch parameters (DESIGN §4), with units and defaults. The controller
// that uses them is the squash-and-stretch issue's work; the settings and their validation are
// part of the scene format already.
#pragma once

#include <string>
#include <vector>

#include "toonfem/math/result.hpp"
#include "toonfem/math/types.hpp"

namespace toonfem {

struct SquashStretchSettings {
  Real max_stretch = 1.6;         ///< sm, ≥ 1: stretch factor approached at high speed   (18)
  Real stretch_rate = 0.25;       ///< sc, s/m, ≥ 0: how fast s approaches sm with speed  (18)
  Real stretch_threshold = 0.5;   ///< α, m/s, ≥ 0: speed below which there is no stretch (17)
  Real min_squash = 0.6;          ///< qm, in (0, 1]: strongest squash along the normal
  Real squash_rate = 0.25;        ///< qc, s/m, ≥ 0
  Real squash_threshold = 0.5;    ///< αq, m/s, ≥ 0: approach speed that starts a squash
  Real restitution = 0.8;         ///< e, in [0, 1]: cartoon restitution of a squash's release
  bool hold_spin = true;          ///< hold the angular velocity during a squash
  std::vector<std::string> squash_with;  ///< obstacles and bodies whose contacts squash this body
  // Beyond the paper (docs/model.md "Animation principles"); the defaults leave the model as above.
  Real exaggeration = 1;          ///< x, in (0, 4]: scales sm − 1, 1 − qm, the anticipation and follow-through
  Real timing = 1;                ///< in (0, 10]: scales the squash's compress/hold/release times and the anticipation lead
  Real anticipation = 0;          ///< lead time, s, in [0, 2] (0 = off): squash before a predicted impact
  Real anticipation_share = 0.5;  ///< in [0, 1]: share of the predicted impact's squash reached at contact
  Real follow_through = 0;        ///< in [0, 1] (0 = off): far parts lag the body's acceleration

  bool operator==(const SquashStretchSettings&) const = default;
};

/// sm and qm with the exaggeration applied: 1 + x (sm − 1) and 1 − x (1 − qm).
Real exaggerated_max_stretch(const SquashStretchSettings& s);
Real exaggerated_min_squash(const SquashStretchSettings& s);

Status validate(const SquashStretchSettings& s);

/// Named styles (the paper's future work asks for sets of values that depict a style):
///   "subtle"  — a hint of stretch at speed, a light squash, lively bounce;
///   "classic" — the defaults above, Tex Avery-ish rubber ball;
///   "rubbery" — strong stretch early, deep squash, bouncy;
///   "jelly"   — very stretchy and squashy, slow to respond, little bounce.
/// squash_with is left empty: which collisions squash is the scene's choice.
Result<SquashStretchSettings> squash_stretch_preset(const std::string& name);
/// The preset names, in the order above.
std::vector<std::string> squash_stretch_preset_names();

}  // namespace toonfem
