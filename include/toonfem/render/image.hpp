// An 8-bit RGBA image (row 0 at the top) and PNG files.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "toonfem/math/result.hpp"

namespace toonfem::render {

struct Image {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgba;  ///< width · height · 4 bytes, row-major from the top

  std::uint8_t* pixel(int x, int y) { return &rgba[4 * (static_cast<std::size_t>(y) * width + x)]; }
  const std::uint8_t* pixel(int x, int y) const { return &rgba[4 * (static_cast<std::size_t>(y) * width + x)]; }
};

/// Writes a PNG through a temporary file and a rename (never half-written).
Status write_png(const Image& image, const std::string& path);
/// Reads an 8-bit RGB or RGBA PNG.
Result<Image> read_png(const std::string& path);

}  // namespace toonfem::render
