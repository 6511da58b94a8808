// One job at a time in an output directory: a bake claims its --out before it writes or deletes
// anything there (SECURITY.md, "What the tool writes").
//
// The claim is two flock(2) locks: DIR/.crowdskin.lock, shared by every process of one job (the
// shards of one bake, whose `identity` is the same) and refused to a job of another identity while
// any holds it; and DIR/.crowdskin.<part>.lock, exclusive, so that the same part (one shard) does not
// run twice at once. The locks go with the process: a killed bake leaves none behind (the empty lock
// files stay, harmless). flock works across processes of one machine and, on Linux, over NFS as a
// POSIX lock.
#pragma once

#include <filesystem>
#include <stdexcept>
#include <string>

namespace cs::io {

// Another job holds the directory (or the same part of this one): the commands' exit code 2.
struct DirectoryBusy : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

class DirectoryClaim {
 public:
  // Claims `dir` (which must exist) for `identity`'s `part`; throws DirectoryBusy naming who holds
  // it, or WriteError when the lock files cannot be made.
  DirectoryClaim(const std::filesystem::path& dir, const std::string& identity, const std::string& part);
  ~DirectoryClaim();
  DirectoryClaim(const DirectoryClaim&) = delete;
  DirectoryClaim& operator=(const DirectoryClaim&) = delete;

 private:
  int job_fd_{-1}, part_fd_{-1};
};

}  // namespace cs::io
