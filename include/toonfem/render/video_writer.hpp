// MP4 through libavcodec/libavformat: H.264 (libx264) where the build has it, MPEG-4 part 2
// otherwise. Written to a temporary file and renamed on close(), so a video is whole or absent.
#pragma once

#include <memory>
#include <string>

#include "toonfem/math/result.hpp"
#include "toonfem/render/image.hpp"

namespace toonfem::render {

class VideoWriter {
 public:
  /// Opens path for frames of width × height (both made even by dropping a last column/row).
  static Result<std::unique_ptr<VideoWriter>> open(const std::string& path, int width, int height, int fps);
  ~VideoWriter();
  Status add(const Image& frame);
  /// Flushes, finishes the file and renames it into place.
  Status close();
  const std::string& codec() const { return codec_; }
  long frames() const { return frames_; }

 private:
  VideoWriter() = default;
  struct Av;
  std::unique_ptr<Av> av_;
  std::string path_, tmp_, codec_;
  long frames_ = 0;
  bool closed_ = false;
};

}  // namespace toonfem::render
