// Progress of a long command for a person at a terminal and for a log file alike.
#pragma once

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <string>

namespace cs::app {

enum class ProgressMode {
  kOff,    // --quiet
  kBar,    // a bar redrawn in place (stderr is a terminal)
  kLines,  // a whole line every `interval` seconds and at the end (a log: a farm's, CI's)
};

// kBar when stderr is a terminal, else kLines; kOff when quiet.
ProgressMode progress_mode_for_stderr(bool quiet);

class Progress {
 public:
  // `what` starts each line ("bake"), `unit` names what is counted ("frames").
  Progress(ProgressMode mode, std::string what, std::string unit, std::uint64_t total, double interval_s = 5.0, std::FILE* out = stderr);
  // `done` items of `total` so far (some may have been done before: `skipped`), `bytes` written so
  // far (0: the line shows no MB/s).
  void update(std::uint64_t done, std::uint64_t skipped, std::uint64_t bytes);
  // The last line (kLines: always; kBar: ends the bar's line).
  void finish(std::uint64_t done, std::uint64_t skipped, std::uint64_t bytes);

 private:
  std::string line(std::uint64_t done, std::uint64_t skipped, std::uint64_t bytes, bool bar) const;
  ProgressMode mode_;
  std::string what_, unit_;
  std::uint64_t total_;
  double interval_;
  std::FILE* out_;
  std::chrono::steady_clock::time_point start_, last_;
};

}  // namespace cs::app
