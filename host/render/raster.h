// A small deterministic software rasteriser for pictures of skinned meshes: z-buffer, Lambert
// shading with one directional light, per-vertex colours, an orthographic camera fitted to bounds,
// a 5x7 bitmap font for labels, a colour bar, and PNG output (stb_image_write).
#pragma once

#include <glm/glm.hpp>

#include <cstdint>
#include <string>
#include <vector>

namespace cs::render {

struct Image {
  int width{0}, height{0};
  std::vector<std::uint8_t> rgb;  // row-major, top row first
  std::vector<float> depth;       // z-buffer, larger = nearer
  Image(int w, int h, glm::vec3 background = glm::vec3(1.0f));
  void set(int x, int y, glm::vec3 c);
  glm::vec3 get(int x, int y) const;
};

// Orthographic view: world -> (pixel x, pixel y, depth) inside a viewport.
struct Camera {
  glm::dmat3 rotation{1.0};  // world to view (view x right, y up, z towards the viewer)
  glm::dvec3 centre{0.0};
  double scale{1.0};         // pixels per model unit
  int vx{0}, vy{0}, vw{0}, vh{0};
  glm::dvec3 project(const glm::dvec3& p) const;
};

// A camera looking at the box [lo, hi] from azimuth / elevation (degrees; 0, 0 looks along -z),
// fitting it into the viewport with a margin.
Camera fit_camera(const glm::dvec3& lo, const glm::dvec3& hi, double azimuth_deg, double elevation_deg, int vx, int vy, int vw, int vh);

// Draws triangles with per-vertex normals and colours, Lambert-shaded (ambient 0.25, light from the
// upper left front), depth-tested against the image's z-buffer.
void draw_mesh(Image& img, const Camera& cam, const std::vector<glm::dvec3>& positions, const std::vector<glm::dvec3>& normals,
               const std::vector<glm::vec3>& colours, const std::vector<std::uint32_t>& indices);

// Text in a 5x7 pixel font (upper-case letters, digits and . , : - + = % / ( ) < > and space;
// lower-case is drawn as upper-case), each font pixel `scale` image pixels.
void draw_text(Image& img, int x, int y, const std::string& text, glm::vec3 colour, int scale = 2);
int text_width(const std::string& text, int scale = 2);

// A horizontal colour bar for values lo..hi with its end labels and a caption.
void draw_colour_bar(Image& img, int x, int y, int w, int h, double lo, double hi, const std::string& caption);

// Blue (0) - cyan - green - yellow - red (1).
glm::vec3 heat(double t);

// The image encoded as PNG.
std::vector<unsigned char> encode_png(const Image& img);

// FNV-1a hash of the pixels (for tests and reproducibility checks).
std::uint64_t checksum(const Image& img);

}  // namespace cs::render
