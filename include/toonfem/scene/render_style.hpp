// The scene's `output.style`: 2D-animation effects the renderer draws from the simulated
// velocities, each off by default (an unstyled render is unchanged pixel for pixel).
//   smear:       the render surface drawn stretched back along each vertex's velocity over the
//                frame interval, as the smear frames of 2D animation;
//   speed_lines: a few lines trailing each body faster than a threshold.
// docs/scene-format.md lists the keys, docs/rendering.md shows them.
#pragma once

#include <array>

#include "toonfem/math/result.hpp"
#include "toonfem/math/types.hpp"

namespace toonfem {

struct SmearStyle {
  bool enabled = false;
  /// A vertex on the trailing side (normal against its velocity v) is drawn moved back by up to
  /// amount × v × frame interval; leading-side vertices stay. 1: the distance of one frame.
  Real amount = 1.0;
};

struct SpeedLineStyle {
  bool enabled = false;
  Real min_speed = 3.0;  ///< m/s: bodies whose centre of mass is slower get none
  int count = 5;         ///< lines per body, spread across its silhouette
  Real length = 0.15;    ///< s: the longest line is the path the body covers in this time
  Real width = 3.0;      ///< px at the line's head (it tapers towards its tail)
  std::array<float, 3> color{0.22f, 0.2f, 0.26f};  ///< sRGB, each in [0, 1]
  Real opacity = 0.85;   ///< in (0, 1]
};

struct RenderStyle {
  SmearStyle smear;
  SpeedLineStyle speed_lines;
};

/// Checks every value of a style; the error's field names the key below `output.style`
/// ("smear.amount", "speed_lines.count", …).
Status validate(const RenderStyle& style);

}  // namespace toonfem
