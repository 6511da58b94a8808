#include "app/progress.h"

#include <unistd.h>

namespace cs::app {

ProgressMode progress_mode_for_stderr(bool quiet) {
  if (quiet) return ProgressMode::kOff;
  return isatty(2) ? ProgressMode::kBar : ProgressMode::kLines;
}

Progress::Progress(ProgressMode mode, std::string what, std::string unit, std::uint64_t total, double interval_s, std::FILE* out)
    : mode_(mode), what_(std::move(what)), unit_(std::move(unit)), total_(total), interval_(interval_s), out_(out),
      start_(std::chrono::steady_clock::now()), last_(start_) {}

std::string Progress::line(std::uint64_t done, std::uint64_t skipped, std::uint64_t bytes, bool bar) const {
  const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const std::uint64_t fresh = done - skipped;
  const double rate = el > 0 ? double(fresh) / el : 0.0;
  const double eta = rate > 0 ? double(total_ - done) / rate : 0.0;
  char buf[256];
  std::string head = what_ + ": ";
  if (bar) {
    const int width = 30, fill = total_ ? int(width * double(done) / double(total_)) : width;
    head += "[" + std::string(std::size_t(fill), '#') + std::string(std::size_t(width - fill), '.') + "] ";
  }
  std::snprintf(buf, sizeof buf, "%llu/%llu %s (%.0f %%), %.2f %s/s", static_cast<unsigned long long>(done),
                static_cast<unsigned long long>(total_), unit_.c_str(), total_ ? 100.0 * double(done) / double(total_) : 100.0, rate, unit_.c_str());
  std::string s = head + buf;
  if (bytes) {  // what writes files says how fast
    std::snprintf(buf, sizeof buf, ", %.1f MB/s", el > 0 ? double(bytes) / 1e6 / el : 0.0);
    s += buf;
  }
  std::snprintf(buf, sizeof buf, ", %.1f s elapsed, ETA %.1f s", el, eta);
  s += buf;
  if (skipped) s += ", " + std::to_string(skipped) + " already done";
  return s;
}

void Progress::update(std::uint64_t done, std::uint64_t skipped, std::uint64_t bytes) {
  if (mode_ == ProgressMode::kOff) return;
  const auto now = std::chrono::steady_clock::now();
  if (mode_ == ProgressMode::kBar) {
    std::fprintf(out_, "\r%s   ", line(done, skipped, bytes, true).c_str());
    std::fflush(out_);
    return;
  }
  if (std::chrono::duration<double>(now - last_).count() < interval_) return;
  last_ = now;
  std::fprintf(out_, "%s\n", line(done, skipped, bytes, false).c_str());
  std::fflush(out_);
}

void Progress::finish(std::uint64_t done, std::uint64_t skipped, std::uint64_t bytes) {
  if (mode_ == ProgressMode::kOff) return;
  if (mode_ == ProgressMode::kBar) std::fprintf(out_, "\r%s\n", line(done, skipped, bytes, true).c_str());
  else std::fprintf(out_, "%s, done\n", line(done, skipped, bytes, false).c_str());
  std::fflush(out_);
}

}  // namespace cs::app
