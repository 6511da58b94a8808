// The rasteriser on tiny scenes (pixel-wise), and `crowdskin render` end to end and on bad arguments.
#include "asset/generate.h"
#include "render/raster.h"

#include "support/shared_assets.h"


#include <gtest/gtest.h>

#include <array>
#include <fstream>
#include <sys/wait.h>

namespace {

// Two quads facing the viewer: a red one at z = 0 covering [-1, 1]^2 and a green one nearer (z = 1)
// covering [0, 1]^2.
void scene(cs::render::Image& img) {
  const std::vector<glm::dvec3> p = {{-1, -1, 0}, {1, -1, 0}, {1, 1, 0}, {-1, 1, 0}, {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
  const std::vector<glm::dvec3> n(8, glm::dvec3(0, 0, 1));
  std::vector<glm::vec3> c(8, glm::vec3(1, 0, 0));
  for (int k = 4; k < 8; ++k) c[std::size_t(k)] = glm::vec3(0, 1, 0);
  const std::vector<std::uint32_t> idx = {4, 5, 6, 4, 6, 7, 0, 1, 2, 0, 2, 3};  // the near quad first: depth test, not order
  const auto cam = cs::render::fit_camera(glm::dvec3(-1, -1, 0), glm::dvec3(1, 1, 1), 0, 0, 0, 0, img.width, img.height);
  cs::render::draw_mesh(img, cam, p, n, c, idx);
}

}  // namespace

TEST(Raster, DepthTestShadingAndBackground) {
  cs::render::Image img(64, 64, glm::vec3(1.0f));
  scene(img);
  const glm::vec3 near = img.get(48, 16), far = img.get(16, 48), bg = img.get(1, 1);
  EXPECT_GT(near.g, 0.5f);  // upper right: the green quad is nearer
  EXPECT_LT(near.r, 0.05f);
  EXPECT_GT(far.r, 0.5f);   // lower left: only the red quad
  EXPECT_LT(far.g, 0.05f);
  EXPECT_EQ(bg, glm::vec3(1.0f));  // outside the fitted margin
  // Facing the viewer, Lambert shade is 0.25 + 0.75 * |n . l| with l = normalize(-0.4, 0.7, 0.6).
  const float shade = 0.25f + 0.75f * 0.6f / std::sqrt(0.16f + 0.49f + 0.36f);
  EXPECT_NEAR(far.r, shade, 1.0f / 255);
}

TEST(Raster, DeterministicImage) {
  cs::render::Image a(64, 64), b(64, 64);
  scene(a);
  scene(b);
  EXPECT_EQ(cs::render::checksum(a), cs::render::checksum(b));
  cs::render::Image c(64, 64);
  EXPECT_NE(cs::render::checksum(a), cs::render::checksum(c));
}

TEST(Raster, TextAndColourBar) {
  cs::render::Image img(120, 60, glm::vec3(1.0f));
  cs::render::draw_text(img, 2, 2, "I", glm::vec3(0.0f), 1);  // 'I': top row columns 1..3
  EXPECT_EQ(img.get(2 + 2, 2), glm::vec3(0.0f));
  EXPECT_EQ(img.get(2 + 0, 2), glm::vec3(1.0f));
  EXPECT_EQ(cs::render::text_width("ABC", 2), 36);
  cs::render::draw_colour_bar(img, 10, 30, 100, 8, 0.0, 1.0, "");
  EXPECT_GT(img.get(10, 30).b, img.get(10, 30).r);    // blue at 0
  EXPECT_GT(img.get(109, 30).r, img.get(109, 30).b);  // red at 1
}

