// Runs the crowdskin command as a user would: the exit code and stdout + stderr together.
#pragma once

#include <array>
#include <cstdio>
#include <string>
#include <sys/wait.h>

namespace cs::test {

struct Run {
  int code;
  std::string out;
};

// `env` is prepended to the command line (e.g. "OCL_ICD_VENDORS=/nonexistent"); `binary` is the
// program (default: the crowdskin command).
inline Run run(const std::string& args, const std::string& env = "", const std::string& binary = CROWDSKIN_BINARY) {
  const std::string cmd = env + " " + binary + " " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf{};
  while (std::size_t n = std::fread(buf.data(), 1, buf.size(), p)) out.append(buf.data(), n);
  const int st = pclose(p);
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, out};
}

}  // namespace cs::test
