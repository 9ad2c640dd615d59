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

}  // namespace toonfem
