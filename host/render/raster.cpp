#include "render/raster.h"

#define STB_IMAGE_WRITE_STATIC
#define STB_IMAGE_WRITE_IMPLEMENTATION
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wunused-function"
#endif
#include <stb/stb_image_write.h>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <map>

namespace cs::render {

Image::Image(int w, int h, glm::vec3 background) : width(w), height(h), rgb(std::size_t(w) * std::size_t(h) * 3), depth(std::size_t(w) * std::size_t(h), -1e30f) {
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) set(x, y, background);
}

void Image::set(int x, int y, glm::vec3 c) {
  if (x < 0 || y < 0 || x >= width || y >= height) return;
  std::uint8_t* p = &rgb[(std::size_t(y) * std::size_t(width) + std::size_t(x)) * 3];
  for (int k = 0; k < 3; ++k) p[k] = std::uint8_t(std::lround(std::clamp(c[k], 0.0f, 1.0f) * 255.0f));
}

glm::vec3 Image::get(int x, int y) const {
  const std::uint8_t* p = &rgb[(std::size_t(y) * std::size_t(width) + std::size_t(x)) * 3];
  return glm::vec3(p[0], p[1], p[2]) / 255.0f;
}

glm::dvec3 Camera::project(const glm::dvec3& p) const {
  const glm::dvec3 v = rotation * (p - centre);
  return {vx + vw * 0.5 + v.x * scale, vy + vh * 0.5 - v.y * scale, v.z};
}

Camera fit_camera(const glm::dvec3& lo, const glm::dvec3& hi, double azimuth_deg, double elevation_deg, int vx, int vy, int vw, int vh) {
  Camera c;
  const double az = glm::radians(azimuth_deg), el = glm::radians(elevation_deg);
  // Rotate the world by -azimuth about y, then by elevation about x.
  const glm::dmat3 ry(std::cos(az), 0, std::sin(az), 0, 1, 0, -std::sin(az), 0, std::cos(az));
  const glm::dmat3 rx(1, 0, 0, 0, std::cos(el), -std::sin(el), 0, std::sin(el), std::cos(el));
  c.rotation = rx * ry;
  c.centre = (lo + hi) * 0.5;
  double ex = 0, ey = 0;
  for (int k = 0; k < 8; ++k) {
    const glm::dvec3 corner((k & 1) ? hi.x : lo.x, (k & 2) ? hi.y : lo.y, (k & 4) ? hi.z : lo.z);
    const glm::dvec3 v = c.rotation * (corner - c.centre);
    ex = std::max(ex, std::abs(v.x));
    ey = std::max(ey, std::abs(v.y));
  }
  c.scale = 0.9 * std::min(vw / std::max(2 * ex, 1e-9), vh / std::max(2 * ey, 1e-9));
  c.vx = vx;
  c.vy = vy;
  c.vw = vw;
  c.vh = vh;
  return c;
}

void draw_mesh(Image& img, const Camera& cam, const std::vector<glm::dvec3>& positions, const std::vector<glm::dvec3>& normals,
               const std::vector<glm::vec3>& colours, const std::vector<std::uint32_t>& indices) {
  std::vector<glm::dvec3> s(positions.size());
  for (std::size_t i = 0; i < positions.size(); ++i) s[i] = cam.project(positions[i]);
  const glm::dvec3 light = glm::normalize(glm::dvec3(-0.4, 0.7, 0.6));  // in view space
  // Normals are interpolated per pixel (Phong): interpolating the two-sided |n . l| per vertex
  // instead leaves zig-zags along the terminator on twisted, skewed triangles.
  std::vector<glm::dvec3> vn(positions.size());
  for (std::size_t i = 0; i < positions.size(); ++i) {
    const glm::dvec3 n = cam.rotation * normals[i];
    const double l = glm::length(n);
    vn[i] = l > 0 ? n / l : glm::dvec3(0.0);
  }
  const int x_lo = std::max(0, cam.vx), x_hi = std::min(img.width, cam.vx + cam.vw);
  const int y_lo = std::max(0, cam.vy), y_hi = std::min(img.height, cam.vy + cam.vh);
  for (std::size_t t = 0; t + 2 < indices.size(); t += 3) {
    const std::uint32_t ia = indices[t], ib = indices[t + 1], ic = indices[t + 2];
    const glm::dvec3 a = s[ia], b = s[ib], c = s[ic];
    const double area = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
    if (std::abs(area) < 1e-12) continue;
    const int x0 = std::max(x_lo, int(std::floor(std::min({a.x, b.x, c.x})))), x1 = std::min(x_hi - 1, int(std::ceil(std::max({a.x, b.x, c.x}))));
    const int y0 = std::max(y_lo, int(std::floor(std::min({a.y, b.y, c.y})))), y1 = std::min(y_hi - 1, int(std::ceil(std::max({a.y, b.y, c.y}))));
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const double px = x + 0.5, py = y + 0.5;
        const double w0 = ((b.x - px) * (c.y - py) - (b.y - py) * (c.x - px)) / area;
        const double w1 = ((c.x - px) * (a.y - py) - (c.y - py) * (a.x - px)) / area;
        const double w2 = 1.0 - w0 - w1;
        if (w0 < 0 || w1 < 0 || w2 < 0) continue;
        const float z = float(w0 * a.z + w1 * b.z + w2 * c.z);
        float& zb = img.depth[std::size_t(y) * std::size_t(img.width) + std::size_t(x)];
        if (z <= zb) continue;
        zb = z;
        const glm::dvec3 n = vn[ia] * w0 + vn[ib] * w1 + vn[ic] * w2;
        const double ln = glm::length(n);
        const double sh = 0.25 + 0.75 * (ln > 0 ? std::abs(glm::dot(n / ln, light)) : 0.0);  // two-sided
        const glm::vec3 col = colours[ia] * float(w0) + colours[ib] * float(w1) + colours[ic] * float(w2);
        img.set(x, y, col * float(sh));
      }
  }
}

namespace {
// 5x7 glyphs, one row per byte (bit 4 = leftmost column).
const std::map<char, std::array<std::uint8_t, 7>>& font() {
  static const std::map<char, std::array<std::uint8_t, 7>> f = {
      {'A', {14, 17, 17, 31, 17, 17, 17}}, {'B', {30, 17, 17, 30, 17, 17, 30}}, {'C', {14, 17, 16, 16, 16, 17, 14}},
      {'D', {30, 17, 17, 17, 17, 17, 30}}, {'E', {31, 16, 16, 30, 16, 16, 31}}, {'F', {31, 16, 16, 30, 16, 16, 16}},
      {'G', {14, 17, 16, 23, 17, 17, 15}}, {'H', {17, 17, 17, 31, 17, 17, 17}}, {'I', {14, 4, 4, 4, 4, 4, 14}},
      {'J', {7, 2, 2, 2, 2, 18, 12}},      {'K', {17, 18, 20, 24, 20, 18, 17}}, {'L', {16, 16, 16, 16, 16, 16, 31}},
      {'M', {17, 27, 21, 21, 17, 17, 17}}, {'N', {17, 17, 25, 21, 19, 17, 17}}, {'O', {14, 17, 17, 17, 17, 17, 14}},
      {'P', {30, 17, 17, 30, 16, 16, 16}}, {'Q', {14, 17, 17, 17, 21, 18, 13}}, {'R', {30, 17, 17, 30, 20, 18, 17}},
      {'S', {15, 16, 16, 14, 1, 1, 30}},   {'T', {31, 4, 4, 4, 4, 4, 4}},       {'U', {17, 17, 17, 17, 17, 17, 14}},
      {'V', {17, 17, 17, 17, 17, 10, 4}},  {'W', {17, 17, 17, 21, 21, 21, 10}}, {'X', {17, 17, 10, 4, 10, 17, 17}},
      {'Y', {17, 17, 10, 4, 4, 4, 4}},     {'Z', {31, 1, 2, 4, 8, 16, 31}},     {'0', {14, 17, 19, 21, 25, 17, 14}},
      {'1', {4, 12, 4, 4, 4, 4, 14}},      {'2', {14, 17, 1, 2, 4, 8, 31}},     {'3', {31, 2, 4, 2, 1, 17, 14}},
      {'4', {2, 6, 10, 18, 31, 2, 2}},     {'5', {31, 16, 30, 1, 1, 17, 14}},   {'6', {6, 8, 16, 30, 17, 17, 14}},
      {'7', {31, 1, 2, 4, 8, 8, 8}},       {'8', {14, 17, 17, 14, 17, 17, 14}}, {'9', {14, 17, 17, 15, 1, 2, 12}},
      {'.', {0, 0, 0, 0, 0, 12, 12}},      {',', {0, 0, 0, 0, 12, 4, 8}},       {':', {0, 12, 12, 0, 12, 12, 0}},
      {'-', {0, 0, 0, 31, 0, 0, 0}},       {'+', {0, 4, 4, 31, 4, 4, 0}},       {'=', {0, 0, 31, 0, 31, 0, 0}},
      {'%', {24, 25, 2, 4, 8, 19, 3}},     {'/', {0, 1, 2, 4, 8, 16, 0}},       {'(', {2, 4, 8, 8, 8, 4, 2}},
      {')', {8, 4, 2, 2, 2, 4, 8}},        {'<', {2, 4, 8, 16, 8, 4, 2}},       {'>', {8, 4, 2, 1, 2, 4, 8}},
      {' ', {0, 0, 0, 0, 0, 0, 0}}};
  return f;
}
}  // namespace

int text_width(const std::string& text, int scale) { return int(text.size()) * 6 * scale; }

void draw_text(Image& img, int x, int y, const std::string& text, glm::vec3 colour, int scale) {
  int cx = x;
  for (char ch : text) {
    const char u = char(std::toupper(static_cast<unsigned char>(ch)));
    const auto it = font().find(u);
    if (it != font().end())
      for (int r = 0; r < 7; ++r)
        for (int c = 0; c < 5; ++c)
          if (it->second[std::size_t(r)] & (16 >> c))
            for (int sy = 0; sy < scale; ++sy)
              for (int sx = 0; sx < scale; ++sx) img.set(cx + c * scale + sx, y + r * scale + sy, colour);
    cx += 6 * scale;
  }
}

glm::vec3 heat(double t) {
  t = std::clamp(t, 0.0, 1.0);
  const glm::vec3 stops[5] = {{0.1f, 0.2f, 0.9f}, {0.0f, 0.8f, 0.9f}, {0.1f, 0.8f, 0.2f}, {0.95f, 0.85f, 0.1f}, {0.9f, 0.1f, 0.1f}};
  const double s = t * 4;
  const int k = std::min(3, int(s));
  return glm::mix(stops[k], stops[k + 1], float(s - k));
}

void draw_colour_bar(Image& img, int x, int y, int w, int h, double lo, double hi, const std::string& caption) {
  for (int i = 0; i < w; ++i)
    for (int j = 0; j < h; ++j) img.set(x + i, y + j, heat(double(i) / std::max(1, w - 1)));
  char a[32], b[32];
  std::snprintf(a, sizeof a, "%.3g", lo);
  std::snprintf(b, sizeof b, "%.3g", hi);
  const glm::vec3 ink(0.1f);
  draw_text(img, x, y + h + 4, a, ink);
  draw_text(img, x + w - text_width(b), y + h + 4, b, ink);
  draw_text(img, x + (w - text_width(caption)) / 2, y - 18, caption, ink);
}

std::vector<unsigned char> encode_png(const Image& img) {
  std::vector<unsigned char> out;
  stbi_write_png_to_func(
      [](void* ctx, void* data, int size) {
        auto* o = static_cast<std::vector<unsigned char>*>(ctx);
        o->insert(o->end(), static_cast<unsigned char*>(data), static_cast<unsigned char*>(data) + size);
      },
      &out, img.width, img.height, 3, img.rgb.data(), img.width * 3);
  return out;
}

std::uint64_t checksum(const Image& img) {
  std::uint64_t h = 1469598103934665603ull;
  for (std::uint8_t c : img.rgb) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

}  // namespace cs::render
