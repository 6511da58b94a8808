// The consumer: only the public header, with the settings an engine has (none of crowdskin's).
// Skins a small crowd of the bundled character for a few frames and checks the results are there
// and finite. Usage: consumer [EXPECTED_ASSETS_PREFIX]: with it, assets_dir() must be under it.
#include <crowdskin/crowdskin.h>

#if defined(GLM_FORCE_RADIANS) || defined(GLM_ENABLE_EXPERIMENTAL) || defined(CL_HPP_ENABLE_EXCEPTIONS) || \
    defined(CL_TARGET_OPENCL_VERSION) || defined(CROWDSKIN_SOURCE_ASSETS) || defined(CROWDSKIN_VERSION)
#error "a crowdskin compile definition reached the consumer"
#endif

#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

int main(int argc, char** argv) {
  std::printf("crowdskin %s, assets in %s\n", crowdskin::version(), crowdskin::assets_dir().c_str());
  if (argc > 1 && crowdskin::assets_dir().rfind(argv[1], 0) != 0) {
    std::printf("FAIL: the assets are not found under the installed prefix %s\n", argv[1]);
    return 1;
  }
  crowdskin::Service svc;
  const int walker = svc.add_character(crowdskin::default_model());
  for (int i = 0; i < 20; ++i) {
    crowdskin::InstanceDesc d;
    d.character = walker;
    d.time_offset = 0.1 * i;
    d.root = crowdskin::Mat4::translation(i, 0, 0);
    svc.add_instance(d);
  }
  try {
    crowdskin::InstanceDesc bad;
    bad.clip = 99;
    svc.add_instance(bad);
    std::printf("FAIL: clip 99 was accepted\n");
    return 1;
  } catch (const std::invalid_argument& e) {
    std::printf("clip 99: %s\n", e.what());
  }
  for (int frame = 0; frame < 3; ++frame) {
    svc.advance(1.0 / 30);
    svc.skin();
    svc.finish();
  }
  const std::uint32_t n = svc.vertex_count(walker), S = svc.stream_floats();
  for (int i = 0; i < 20; ++i) {
    const float* v = svc.vertices(i);
    for (std::uint32_t k = 0; k < n * S; k += S)
      if (!std::isfinite(v[k]) || std::abs(v[k] - float(i)) > 3.f) {
        std::printf("FAIL: instance %d vertex %u at x = %f\n", i, k / S, double(v[k]));
        return 1;
      }
  }
  std::printf("OK: %d instances of %u vertices on %s\n", 20, n, svc.device().name.c_str());
  return 0;
}
