#include "app/vat.h"

#include "io/write.h"

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfIO.h>
#include <ImfOutputFile.h>
#include <png.h>

#include <cerrno>
#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <stdexcept>

namespace cs::app {

namespace fs = std::filesystem;

VatLayout VatLayout::make(std::uint32_t vertices, std::uint32_t instances, std::uint32_t max_width, std::uint32_t max_rows,
                          std::size_t max_page_bytes) {
  VatLayout l;
  l.vertices = vertices;
  l.instances = instances;
  l.width = std::min(vertices, max_width);
  l.rows_per_instance = (vertices + l.width - 1) / l.width;
  l.padding = l.rows_per_instance * l.width - vertices;
  const std::uint64_t rows = std::uint64_t(instances) * l.rows_per_instance;
  if (rows > max_rows)
    throw std::invalid_argument("--format vat: one frame of " + std::to_string(instances) + " instances needs " + std::to_string(rows) +
                                " texture rows, more than --vat-max-rows " + std::to_string(max_rows) +
                                "; bake fewer instances per texture (engines play one baked instance many times)");
  l.rows_per_frame = std::uint32_t(rows);
  const std::size_t frame_bytes = std::size_t(rows) * l.width * 6 * sizeof(float);  // positions and normals while a page is built
  l.frames_per_page = std::max<std::uint32_t>(1, std::min<std::uint32_t>(max_rows / l.rows_per_frame, std::uint32_t(std::max<std::size_t>(1, max_page_bytes / frame_bytes))));
  return l;
}

namespace {
// OpenEXR's output over the FILE* of io::create_temporary (OpenEXR's own file stream would open the
// name and follow a planted symlink). A failed write throws, with the system's reason.
class ExrFile : public Imf::OStream {
 public:
  ExrFile(FILE* f, const std::string& name) : Imf::OStream(name.c_str()), f_(f) {}
  void write(const char c[], int n) override {
    if (std::fwrite(c, 1, std::size_t(n), f_) != std::size_t(n)) throw std::runtime_error(std::strerror(errno ? errno : EIO));
  }
  uint64_t tellp() override { return uint64_t(std::ftell(f_)); }
  void seekp(uint64_t pos) override {
    if (std::fseek(f_, long(pos), SEEK_SET) != 0) throw std::runtime_error(std::strerror(errno));
  }

 private:
  FILE* f_;
};
}  // namespace

void write_exr_rgb(const fs::path& path, std::uint32_t width, std::uint32_t height, const float* rgb, bool half) {
  io::require_directory_of(path);
  const fs::path tmp = path.string() + ".tmp";
  FILE* f = io::create_temporary(tmp);
  try {
    Imf::Header header{int(width), int(height)};
    header.compression() = Imf::NO_COMPRESSION;
    const Imf::PixelType type = half ? Imf::HALF : Imf::FLOAT;
    for (const char* ch : {"R", "G", "B"}) header.channels().insert(ch, Imf::Channel(type));
    std::vector<::half> h;
    Imf::FrameBuffer fb;
    const std::size_t xs = half ? 3 * sizeof(::half) : 3 * sizeof(float);
    const char* base = reinterpret_cast<const char*>(rgb);
    if (half) {
      h.assign(rgb, rgb + std::size_t(width) * height * 3);
      base = reinterpret_cast<const char*>(h.data());
    }
    const std::size_t cs = half ? sizeof(::half) : sizeof(float);
    fb.insert("R", Imf::Slice(type, const_cast<char*>(base), xs, xs * width));
    fb.insert("G", Imf::Slice(type, const_cast<char*>(base + cs), xs, xs * width));
    fb.insert("B", Imf::Slice(type, const_cast<char*>(base + 2 * cs), xs, xs * width));
    {
      ExrFile out(f, tmp.string());
      Imf::OutputFile file(out, header);
      file.setFrameBuffer(fb);
      file.writePixels(int(height));
    }
    if (std::fflush(f) != 0) throw std::runtime_error(std::strerror(errno));
    FILE* closing = f;
    f = nullptr;
    if (std::fclose(closing) != 0) throw std::runtime_error(std::strerror(errno));
  } catch (const std::exception& e) {
    if (f) std::fclose(f);
    std::error_code ec;
    fs::remove(tmp, ec);
    throw io::WriteError(path.string() + ": OpenEXR could not write it: " + e.what());
  }
  io::rename_into_place(tmp, path);
}

namespace {
struct PngError {
  std::string message;
};
void png_fail(png_structp png, png_const_charp msg) {
  static_cast<PngError*>(png_get_error_ptr(png))->message = msg;
  png_longjmp(png, 1);
}
void png_quiet(png_structp, png_const_charp) {}
// libpng's output: the ostream of io::write_file, which keeps the system's reason of a failed write.
void png_to_stream(png_structp png, png_bytep data, png_size_t n) {
  auto* out = static_cast<std::ostream*>(png_get_io_ptr(png));
  if (!out->write(reinterpret_cast<const char*>(data), std::streamsize(n))) png_error(png, "write error");
}
void png_no_flush(png_structp) {}
}  // namespace

void write_png16_rgb(const fs::path& path, std::uint32_t width, std::uint32_t height, const std::uint16_t* rgb, int zlib_level) {
  io::write_file(path, [&](std::ostream& out) {
    PngError err;
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &err, png_fail, png_quiet);
    png_infop info = png ? png_create_info_struct(png) : nullptr;
    volatile bool ok = png && info;
    if (ok && setjmp(png_jmpbuf(png)) == 0) {
      png_set_write_fn(png, &out, png_to_stream, png_no_flush);
      png_set_IHDR(png, info, width, height, 16, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
      png_set_compression_level(png, zlib_level);
      png_set_filter(png, 0, PNG_FILTER_NONE);
      png_write_info(png, info);
      png_set_swap(png);  // PNG stores 16-bit samples big-endian
      for (std::uint32_t y = 0; y < height; ++y)
        png_write_row(png, reinterpret_cast<png_const_bytep>(rgb + std::size_t(y) * width * 3));
      png_write_end(png, info);
    } else {
      ok = false;
    }
    if (png) png_destroy_write_struct(&png, &info);
    if (!ok) throw std::runtime_error("libpng: " + (err.message.empty() ? std::string("cannot start") : err.message));
  });
}

std::vector<float> read_exr_rgb(const fs::path& path, std::uint32_t* width, std::uint32_t* height) {
  try {
    Imf::InputFile file(path.c_str());
    const auto dw = file.header().dataWindow();
    const int w = dw.max.x - dw.min.x + 1, h = dw.max.y - dw.min.y + 1;
    std::vector<float> out(std::size_t(w) * std::size_t(h) * 3);
    Imf::FrameBuffer fb;
    const std::size_t xs = 3 * sizeof(float);
    char* base = reinterpret_cast<char*>(out.data()) - (std::ptrdiff_t(dw.min.x) + std::ptrdiff_t(dw.min.y) * w) * std::ptrdiff_t(xs);
    fb.insert("R", Imf::Slice(Imf::FLOAT, base, xs, xs * std::size_t(w)));
    fb.insert("G", Imf::Slice(Imf::FLOAT, base + sizeof(float), xs, xs * std::size_t(w)));
    fb.insert("B", Imf::Slice(Imf::FLOAT, base + 2 * sizeof(float), xs, xs * std::size_t(w)));
    file.setFrameBuffer(fb);
    file.readPixels(dw.min.y, dw.max.y);
    *width = std::uint32_t(w);
    *height = std::uint32_t(h);
    return out;
  } catch (const std::exception& e) {
    throw std::runtime_error(path.string() + ": not a readable OpenEXR file: " + e.what());
  }
}

std::vector<std::uint16_t> read_png16_rgb(const fs::path& path, std::uint32_t* width, std::uint32_t* height) {
  FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw std::runtime_error(path.string() + ": cannot be read");
  PngError err;
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &err, png_fail, png_quiet);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  std::vector<std::uint16_t> out;
  volatile bool ok = png && info;
  if (ok && setjmp(png_jmpbuf(png)) == 0) {
    png_init_io(png, f);
    png_read_info(png, info);
    const auto w = png_get_image_width(png, info), h = png_get_image_height(png, info);
    if (png_get_bit_depth(png, info) != 16 || png_get_color_type(png, info) != PNG_COLOR_TYPE_RGB) {
      err.message = "not a 16-bit RGB PNG";
      ok = false;
    } else {
      png_set_swap(png);
      out.resize(std::size_t(w) * h * 3);
      for (std::uint32_t y = 0; y < h; ++y) png_read_row(png, reinterpret_cast<png_bytep>(out.data() + std::size_t(y) * w * 3), nullptr);
      *width = w;
      *height = h;
    }
  } else {
    ok = false;
  }
  if (png) png_destroy_read_struct(&png, &info, nullptr);
  std::fclose(f);
  if (!ok) throw std::runtime_error(path.string() + ": " + (err.message.empty() ? "not a readable PNG" : err.message));
  return out;
}

}  // namespace cs::app
