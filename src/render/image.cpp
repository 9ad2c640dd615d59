#include "toonfem/render/image.hpp"

#include <png.h>

#include <cerrno>
#include <cstdio>
#include <filesystem>
#include <memory>

#include "toonfem/io/atomic_file.hpp"

namespace toonfem::render {

Status write_png(const Image& image, const std::string& path) {
  if (image.width <= 0 || image.height <= 0 || image.rgba.size() != 4u * image.width * image.height)
    return Error{"image has no pixels or the wrong size", path};
  const std::string tmp = io::temp_path(path);
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) return Error{"cannot write: " + io::os_error(errno), path};
  errno = 0;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!png || !info || setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    const int error = errno;  // libpng's write error is a failed fwrite: say why
    std::fclose(f);
    std::remove(tmp.c_str());
    return Error{error ? "cannot write: " + io::os_error(error) : std::string("PNG encoding failed"), path};
  }
  png_init_io(png, f);
  png_set_IHDR(png, info, image.width, image.height, 8, PNG_COLOR_TYPE_RGBA, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  for (int y = 0; y < image.height; ++y) png_write_row(png, image.rgba.data() + 4u * image.width * y);
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  if (std::fclose(f) != 0) {
    const int error = errno;
    std::remove(tmp.c_str());
    return Error{"cannot write: " + io::os_error(error), path};
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    return Error{"cannot move the finished file into place: " + ec.message(), path};
  }
  return Ok{};
}

Result<Image> read_png(const std::string& path) {
  png_image img{};
  img.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&img, path.c_str())) return Error{"cannot read PNG", path};
  img.format = PNG_FORMAT_RGBA;
  Image out;
  out.width = static_cast<int>(img.width);
  out.height = static_cast<int>(img.height);
  out.rgba.resize(PNG_IMAGE_SIZE(img));
  if (!png_image_finish_read(&img, nullptr, out.rgba.data(), 0, nullptr)) {
    png_image_free(&img);
    return Error{"cannot decode PNG", path};
  }
  return out;
}

}  // namespace toonfem::render
