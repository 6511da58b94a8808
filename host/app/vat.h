// Vertex animation textures (VAT), the format game engines use to play baked crowds on the GPU
// (Houdini Labs VAT, Unreal's AnimToTexture, Unity): one texel per vertex, one row block per frame.
//
// Layout: a row holds `width` texels; an instance's vertices fill `rows_per_instance` rows
// (vertex v at column v % width, row v / width; the last row's `padding` texels repeat the last
// vertex); a frame is a block of instances x rows_per_instance rows, instance after instance; a
// page (one texture file per stream and encoding) holds `frames_per_page` consecutive frames of the
// bake (of this shard), so no texture is taller than max_rows.
// Encodings: OpenEXR RGB (float32 or half, uncompressed: a lossless, fast write) and 16-bit RGB PNG,
// positions as (p - min) / (max - min) over the page's bounds, normals as n * 0.5 + 0.5.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace cs::app {

struct VatLayout {
  std::uint32_t vertices{0}, instances{0};
  std::uint32_t width{0}, rows_per_instance{0}, padding{0};
  std::uint32_t rows_per_frame{0}, frames_per_page{0};
  // Throws std::invalid_argument when one frame's rows exceed max_rows.
  static VatLayout make(std::uint32_t vertices, std::uint32_t instances, std::uint32_t max_width, std::uint32_t max_rows,
                        std::size_t max_page_bytes);
};

// Writers: to path.tmp, checked, renamed into place. Throw io::WriteError naming the file.
void write_exr_rgb(const std::filesystem::path& path, std::uint32_t width, std::uint32_t height, const float* rgb, bool half);
void write_png16_rgb(const std::filesystem::path& path, std::uint32_t width, std::uint32_t height, const std::uint16_t* rgb, int zlib_level);
// Readers (tests, tools): RGB, row after row. Throw std::runtime_error naming the file.
std::vector<float> read_exr_rgb(const std::filesystem::path& path, std::uint32_t* width, std::uint32_t* height);
std::vector<std::uint16_t> read_png16_rgb(const std::filesystem::path& path, std::uint32_t* width, std::uint32_t* height);

// The 16-bit code of x in [lo, hi], rounded to nearest (lo == hi: 0), and back. `scale` is
// unorm16_scale(lo, hi); the arithmetic is in double, so the code is within half a step of x.
inline double unorm16_scale(float lo, float hi) { return hi > lo ? 65535.0 / (double(hi) - double(lo)) : 0.0; }
inline std::uint16_t unorm16(float x, float lo, double scale) {
  const double t = (double(x) - double(lo)) * scale;
  return std::uint16_t((t < 0 ? 0.0 : t > 65535.0 ? 65535.0 : t) + 0.5);
}
inline std::uint16_t unorm16(float x, float lo, float hi) { return unorm16(x, lo, unorm16_scale(lo, hi)); }
inline float from_unorm16(std::uint16_t c, float lo, float hi) { return lo + (hi - lo) * (float(c) / 65535.f); }

}  // namespace cs::app
