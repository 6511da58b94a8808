// Runs the crowdskin command as a user would: the exit code and stdout + stderr together.
#pragma once

#include <array>
#include <cstdio>
#include <sstream>
#include <string>
#include <cstdlib>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

namespace cs::test {

struct Run {
  int code;
  std::string out;      // stdout, then stderr
  std::string std_out;  // stdout alone: what a --json command prints, whatever the driver says on stderr
};

// `env` is prepended to the command line (e.g. "OCL_ICD_VENDORS=/nonexistent"); `binary` is the
// program (default: the crowdskin command). stderr goes through a temporary file, so that a JSON
// result can be parsed from stdout alone (PoCL's compiler may print to stderr on a cold cache).
inline Run run(const std::string& args, const std::string& env = "", const std::string& binary = CROWDSKIN_BINARY) {
  char err_path[] = "/tmp/crowdskin-test-stderr-XXXXXX";
  const int fd = mkstemp(err_path);
  if (fd >= 0) close(fd);
  // Without a temporary file, stderr joins stdout (std_out then holds both, as `out` does).
  const std::string cmd = env + " " + binary + " " + args + (fd >= 0 ? std::string(" 2>") + err_path : std::string(" 2>&1"));
  FILE* p = popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf{};
  while (std::size_t n = std::fread(buf.data(), 1, buf.size(), p)) out.append(buf.data(), n);
  const int st = pclose(p);
  std::string err;
  if (fd >= 0) {
    if (FILE* e = std::fopen(err_path, "rb")) {
      while (std::size_t n = std::fread(buf.data(), 1, buf.size(), e)) err.append(buf.data(), n);
      std::fclose(e);
    }
    std::remove(err_path);
  }
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, out + err, out};
}

// Runs the crowdskin command (arguments split at spaces, no shell; its stdout goes to /dev/null, its
// stderr to `err`) and returns its exit code and its peak resident memory (bytes), from wait4's rusage
// of that process.
struct Measured {
  int code;
  std::size_t peak_rss;
  std::string err;  // what it said on stderr: why it failed, or a sanitizer's report
};
inline Measured run_measured(const std::string& args) {
  std::vector<std::string> words{CROWDSKIN_BINARY};
  std::istringstream in(args);
  for (std::string w; in >> w;) words.push_back(w);
  char err_path[] = "/tmp/crowdskin-test-stderr-XXXXXX";
  const int err_fd = mkstemp(err_path);
  std::fflush(nullptr);
  const pid_t pid = fork();
  if (pid == 0) {
    std::vector<char*> argv;
    for (auto& w : words) argv.push_back(w.data());
    argv.push_back(nullptr);
    if (FILE* null = std::fopen("/dev/null", "w")) {
      dup2(fileno(null), 1);
      dup2(err_fd >= 0 ? err_fd : fileno(null), 2);
    }
    execv(argv[0], argv.data());
    _exit(127);
  }
  int status = 0;
  rusage ru{};
  const bool waited = pid >= 0 && wait4(pid, &status, 0, &ru) == pid;
  std::string err;
  if (err_fd >= 0) {
    std::array<char, 4096> buf{};
    lseek(err_fd, 0, SEEK_SET);
    for (ssize_t n; (n = read(err_fd, buf.data(), buf.size())) > 0;) err.append(buf.data(), std::size_t(n));
    close(err_fd);
    std::remove(err_path);
  }
  if (!waited) return {-1, 0, err};
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, std::size_t(ru.ru_maxrss) * 1024, err};
}

}  // namespace cs::test
