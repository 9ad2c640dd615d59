#include "toonfem/scene/render_style.hpp"

#include <cmath>
#include <sstream>
#include <string>

#include "toonfem/scene/scene.hpp"

namespace toonfem {
namespace {

/// An error unless lo ≤ v ≤ hi (lo_open: lo < v), naming the field and the value.
Status in_range(const char* field, Real v, Real lo, Real hi, const char* unit, bool lo_open = false) {
  if (std::isfinite(v) && (lo_open ? v > lo : v >= lo) && v <= hi) return Ok{};
  std::ostringstream s;
  s << "must be in " << (lo_open ? "(" : "[") << lo << ", " << hi << "]" << unit << " (got " << v << ")";
  return Error{s.str(), "", 0, field};
}

}  // namespace

Status validate(const RenderStyle& style) {
  const SmearStyle& m = style.smear;
  const SpeedLineStyle& l = style.speed_lines;
  if (auto s = in_range("smear.amount", m.amount, 0, 10, " frames of motion"); !s) return s;
  if (auto s = in_range("speed_lines.min_speed", l.min_speed, 0, kMaxSpeed, " m/s"); !s) return s;
  if (auto s = in_range("speed_lines.count", l.count, 1, 64, " lines"); !s) return s;
  if (auto s = in_range("speed_lines.length", l.length, 0, 10, " s", true); !s) return s;
  if (auto s = in_range("speed_lines.width", l.width, 0, 100, " px", true); !s) return s;
  for (const float c : l.color)
    if (auto s = in_range("speed_lines.color", c, 0, 1, ""); !s) return s;
  if (auto s = in_range("speed_lines.opacity", l.opacity, 0, 1, "", true); !s) return s;
  return Ok{};
}

}  // namespace toonfem
