#include "io/claim.h"

#include "io/write.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <thread>

namespace cs::io {

namespace fs = std::filesystem;

namespace {

int open_lock(const fs::path& p) {
  const int fd = ::open(p.c_str(), O_RDWR | O_CREAT | O_NOFOLLOW | O_CLOEXEC, 0644);
  if (fd < 0) throw WriteError(p.string() + ": the lock file cannot be opened: " + std::strerror(errno));
  return fd;
}

// The job lock file's text: the identity (no pid: two runs of one bake leave the same bytes).
std::string read_all(int fd) {
  std::string s(256, '\0');
  const ssize_t n = ::pread(fd, s.data(), s.size(), 0);
  s.resize(n > 0 ? std::size_t(n) : 0);
  while (!s.empty() && (s.back() == '\n' || s.back() == '\0')) s.pop_back();
  return s;
}
void write_all(int fd, const std::string& s) {
  if (::ftruncate(fd, 0) != 0 || ::pwrite(fd, s.data(), s.size(), 0) != ssize_t(s.size()))
    throw WriteError(std::string("the lock file cannot be written: ") + std::strerror(errno));
}

}  // namespace

DirectoryClaim::DirectoryClaim(const fs::path& dir, const std::string& identity, const std::string& part) {
  const fs::path job = dir / ".crowdskin.lock";
  job_fd_ = open_lock(job);
  const std::string& mine = identity;
  // Alone: write our identity and keep a shared lock. Else join a job of the same identity. A holder
  // of the exclusive lock is starting up (microseconds): wait for it a little.
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  for (;;) {
    if (::flock(job_fd_, LOCK_EX | LOCK_NB) == 0) {
      write_all(job_fd_, mine);
      ::flock(job_fd_, LOCK_SH);  // not atomic: another job may slip in between, which the check below sees
    } else if (::flock(job_fd_, LOCK_SH | LOCK_NB) != 0) {
      if (std::chrono::steady_clock::now() < give_up) {
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
        continue;
      }
      ::close(job_fd_);
      throw DirectoryBusy(dir.string() + ": another bake is starting in this directory (" + job.string() + " stays locked); wait for it or use another --out");
    }
    if (read_all(job_fd_) == identity) break;
    ::close(job_fd_);
    throw DirectoryBusy(dir.string() + ": another bake is writing into this directory (" + job.string() +
                        " is held for a bake of other settings); wait for it to finish, or use another --out");
  }
  const fs::path part_lock = dir / (".crowdskin." + part + ".lock");
  part_fd_ = open_lock(part_lock);
  if (::flock(part_fd_, LOCK_EX | LOCK_NB) != 0) {
    ::close(part_fd_);
    ::close(job_fd_);
    throw DirectoryBusy(dir.string() + ": " + part + " of this bake is already running (" + part_lock.string() + " is held); wait for it to finish");
  }
}

DirectoryClaim::~DirectoryClaim() {
  if (part_fd_ >= 0) ::close(part_fd_);
  if (job_fd_ >= 0) ::close(job_fd_);
}

}  // namespace cs::io
