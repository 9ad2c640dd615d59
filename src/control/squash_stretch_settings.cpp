#include "toonfem/control/squash_stretch_settings.hpp"

#include <algorithm>
#include <cmath>

namespace toonfem {
namespace {
constexpr Real kMinExaggeratedSquash = 0.1 - 1e-12;  // 1 − 0.9, with rounding room
}  // namespace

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
  if (!(s.exaggeration > 0 && s.exaggeration <= 4)) return bad("exaggeration", "must be in (0, 4]", s.exaggeration);
  if (!(exaggerated_min_squash(s) >= std::min(s.min_squash, kMinExaggeratedSquash)))
    return bad("exaggeration", "times (1 − min_squash) must be at most 0.9 (the squash would flatten the body)", s.exaggeration);
  if (!(s.timing > 0 && s.timing <= 10)) return bad("timing", "must be in (0, 10]", s.timing);
  if (!(s.anticipation >= 0 && s.anticipation <= 2)) return bad("anticipation", "must be in [0, 2] s", s.anticipation);
  if (!(s.anticipation_share >= 0 && s.anticipation_share <= 1))
    return bad("anticipation_share", "must be in [0, 1]", s.anticipation_share);
  if (!(s.follow_through >= 0 && s.follow_through <= 1)) return bad("follow_through", "must be in [0, 1]", s.follow_through);
  if (!(s.follow_through * s.exaggeration <= 1))  // beyond it, a supported body's own swing feeds back through its support
    return bad("exaggeration", "times follow_through must be at most 1", s.exaggeration);
  return Ok{};
}

Real exaggerated_max_stretch(const SquashStretchSettings& s) { return 1 + s.exaggeration * (s.max_stretch - 1); }
Real exaggerated_min_squash(const SquashStretchSettings& s) { return 1 - s.exaggeration * (1 - s.min_squash); }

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
