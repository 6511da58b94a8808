// `crowdskin run`: animate and skin a crowd with the Service and report throughput per method.
#pragma once

#include "anim/crowd.h"
#include "app/progress.h"
#include "asset/file_access.h"
#include "cl/probe.h"
#include "engine/service.h"

#include <optional>
#include <string>
#include <vector>

namespace cs::app {

struct RunOptions {
  // glTF paths or synthetic:V,J,K: one crowd of all of them, the instances spread over them in equal
  // parts (the first characters take the remainder), skinned by one Service per method.
  std::vector<std::string> models;
  asset::FileAccess access;  // which files the model may reference (--allow-outside)
  std::uint32_t instances{1000};
  std::uint32_t frames{60};
  double fps{30};
  std::vector<skin::Method> methods{skin::all_methods()};
  std::string device;  // a selector, or several separated by commas (the work is split between them)
  std::uint64_t seed{1};
  ProgressMode progress{ProgressMode::kOff};  // on stderr (app/progress.h)
  std::size_t memory_cap{0};  // bytes for all buffers of the run, shared equally by the methods' Services (0:
                              // ServiceOptions' default share of each device's global memory); a crowd that does
                              // not fit is skinned in groups that do (GroupedCrowd), every group every frame
  skin::Layout layout{skin::Layout::kInstanceMajor};
  skin::Format format{skin::Format::kF32};
  // Instances per batch (0: as large as memory allows). Unset: 256 where some device is not a CPU, so
  // that the host evaluates one batch's poses while the device skins the previous one; 0 where every
  // device is a CPU, whose cores the pose threads would take from the kernels (docs/PERFORMANCE.md).
  std::optional<std::uint32_t> max_batch;
  bool roofline{true};  // run the bandwidth and FMA probes first
};

struct RunReport {
  skin::Method method{skin::Method::kDlb};
  double kernel_vps{0};      // skinned vertices per second of kernel time
  double end_to_end_vps{0};  // per second of wall time (pose evaluation, upload, kernels, results ready)
  double ms_per_frame{0};    // median wall time per frame
  double kernel_ms_per_frame{0};  // median kernel time per frame
  double pose_ms_per_frame{0};    // median pose evaluation time per frame
  double ratio_to_lbs{0};    // median over frames of this method's kernel time / LBS's in the same frame (the
                             // methods take turns each frame); 0 when LBS was not run
  std::size_t batches{0};
  std::uint32_t groups{1};  // > 1: the crowd did not fit the memory limit and was skinned in this many groups per frame
  double overlap_ms_per_frame{0};
  std::vector<crowdskin::Service::DeviceShare> devices;  // the split between devices after the run
  double roofline_vps{0};           // this method's roofline on the device (probes of the same run)
  double fraction_of_roofline{0};   // kernel_vps / roofline_vps  // median of pose + kernel - wall: host work hidden behind kernels
  // The scale path the dual quaternion kernels took in the last frame (skin/scale_split.h) and why,
  // and the first singular joint ("" if none).
  crowdskin::Service::ScaleReport scale;
};

// One character of the crowd.
struct RunCharacter {
  std::string model;
  std::uint32_t vertices{0}, joints{0}, instances{0};
  // Per method (RunResult::reports' order): the scale path its kernels took in the last frame, and why.
  std::vector<crowdskin::Service::ScaleReport> scale;
};

struct RunResult {
  std::string device, model;  // model: the models, comma-separated
  cl::Roofline roofline;  // measured at the start of the run (roofline probes), 0 when skipped
  std::uint32_t vertices{0}, joints{0}, instances{0}, frames{0};  // vertices: per instance on average; joints: the most
  std::uint64_t vertices_per_frame{0};  // every instance's, all characters
  std::vector<RunCharacter> characters;
  skin::Format format{skin::Format::kF32};
  std::uint32_t max_batch{0};  // instances per batch the run used (0: as large as memory allows)
  std::vector<RunReport> reports;
};

// Loads the model (or makes the synthetic one), runs every method; throws asset::LoadError,
// cl::NoDevice / NoPlatform, std::invalid_argument.
RunResult run_crowd(const RunOptions& opt);
std::string run_json(const RunResult& r);
std::string run_table(const RunResult& r);

// Adds `descs` as instances of character `ch` to `svc` (their `character` set to it); returns the
// first instance id.
int add_instances(crowdskin::Service& svc, int ch, std::vector<crowdskin::InstanceDesc> descs);

// Service::group_sizes (the engine plans the groups), or zeros instead of its MemoryLimitError when
// not `require`d.
std::vector<std::uint32_t> group_sizes(crowdskin::Service& svc, const std::vector<int>& chs, const std::vector<std::uint32_t>& instances,
                                       bool require = true);
inline std::uint32_t group_size(crowdskin::Service& svc, int ch, std::uint32_t instances, bool require = true) {
  return group_sizes(svc, {ch}, {instances}, require)[0];
}

// A crowd larger than the Service can hold, skinned in groups: the Service holds the first group's
// instances (ids first .. first + size - 1), and assign(g) sets group g's descriptions into them
// (the last group's spare instances are made invisible). One group: the crowd as it is.
class GroupedCrowd {
 public:
  // hide_spare: the last group's spare instances are made invisible (the instance-major layout), else
  // they repeat the group's last instance.
  GroupedCrowd(crowdskin::Service& svc, int ch, std::vector<crowdskin::InstanceDesc> descs, std::uint32_t size, bool hide_spare = true);
  std::uint32_t groups() const { return std::uint32_t((specs_.size() + size_ - 1) / size_); }
  // Group g in the Service: returns its first crowd index; count() instances from there. A group past
  // the last (another character's crowd has more groups) hides every instance (hide_spare), else keeps
  // the last group.
  std::uint32_t assign(std::uint32_t g);
  std::uint32_t count(std::uint32_t g) const {
    return g < groups() ? std::min<std::uint32_t>(size_, std::uint32_t(specs_.size()) - g * size_) : 0;
  }
  int id(std::uint32_t k) const { return first_ + int(k); }  // the Service's id of the group's k-th instance

 private:
  crowdskin::Service& svc_;
  int ch_, first_{0};
  std::vector<crowdskin::InstanceDesc> specs_;  // the crowd's descriptions (character ch_)
  std::uint32_t size_, current_{0};
  bool hide_spare_;
};

// "0,1" -> {"0", "1"}; a selector without commas -> {} (the single-device path).
std::vector<std::string> split_devices(const std::string& sel);

}  // namespace cs::app
