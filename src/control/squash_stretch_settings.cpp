#include "toonfem/control/squash_stretch_settings.hpp"

#include <cmath>

namespace toonfem {

Status validate(const SquashStretchSettings& s) {
  const auto bad = [](const char* field, const char* rule, Real v) {
    return Error{std::string(rule) + " (got " + std::to_string(v) + ")", "", 0, field};
  };
  if (!(s.max_stretch >= 1) || !std::isfinite(s.max_stretch)) return bad("max_stretch", "must be ≥ 1", s.max_stretch);
  if (!(s.stretch_rate >= 0) || !std::isfinite(s.stretch_rate)) return bad("stretch_rate", "must be ≥ 0 s/m", s.stretch_rate);
  if (!(s.stretch_threshold >= 0) || !std::isfinite(s.stretch_threshold))
    return bad("stretch_threshold", "must be ≥ 0 m/s", s.stretch_threshold);
  if (!(s.min_squash > 0 && s.min_squash <= 1)) return bad("min_squash", "must be in (0, 1]", s.min_squash);
  if (!(s.squash_rate >= 0) || !std::isfinite(s.squash_rate)) return bad("squash_rate", "must be ≥ 0 s/m", s.squash_rate);
  if (!(s.squash_threshold >= 0) || !std::isfinite(s.squash_threshold))
    return bad("squash_threshold", "must be ≥ 0 m/s", s.squash_threshold);
  if (!(s.restitution >= 0 && s.restitution <= 1)) return bad("restitution", "must be in [0, 1]", s.restitution);
  return Ok{};
}

Result<SquashStretchSettings> squash_stretch_preset(const std::string& name) {
  SquashStretchSettings s;
  if (name == "subtle") {
    s.max_stretch = 1.2, s.stretch_rate = 0.15, s.stretch_threshold = 1.0;
    s.min_squash = 0.85, s.squash_rate = 0.2, s.squash_threshold = 1.0, s.restitution = 0.85;
  } else if (name == "classic") {
    // the defaults
  } else if (name == "rubbery") {
    s.max_stretch = 1.9, s.stretch_rate = 0.4, s.stretch_threshold = 0.3;
    s.min_squash = 0.45, s.squash_rate = 0.4, s.squash_threshold = 0.3, s.restitution = 0.9;
  } else if (name == "jelly") {
    s.max_stretch = 2.2, s.stretch_rate = 0.5, s.stretch_threshold = 0.2;
    s.min_squash = 0.35, s.squash_rate = 0.6, s.squash_threshold = 0.2, s.restitution = 0.4;
  } else {
    return Error{"unknown preset '" + name + "' (expected subtle, classic, rubbery or jelly)", "", 0, "preset"};
  }
  return s;
}

std::vector<std::string> squash_stretch_preset_names() { return {"subtle", "classic", "rubbery", "jelly"}; }

}  // namespace toonfem
