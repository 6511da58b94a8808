// Output files: atomic writes, one error type naming the file and why; JSON escaping.
#include "io/json.h"
#include "io/write.h"

#include "support/files.h"
#include "support/shared_assets.h"

#include <gtest/gtest.h>

#include <filesystem>

TEST(Write, AtomicWriteLeavesNoTemporaryFile) {
  const std::string dir = cs::test::temp_dir("io-write");
  const std::string path = dir + "/a.bin";
  const std::string text = "crowdskin";
  cs::io::write_file(path, text.data(), text.size());
  EXPECT_EQ(cs::test::read_file(path), text);
  cs::io::write_file(path, nullptr, 0);  // an empty file replaces it
  EXPECT_EQ(cs::test::read_file(path), "");
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
  std::filesystem::remove_all(dir);
}

TEST(Write, UnwritablePlacesAreWriteErrorsNamingTheFile) {
  const struct {
    const char* path;
    const char* says;
  } bad[] = {
      {"/proc/crowdskin-no/a.bin", "/proc/crowdskin-no/a.bin: directory /proc/crowdskin-no does not exist"},
      {"/proc/version", "/proc/version.tmp: cannot be created"},
  };
  for (const auto& b : bad) {
    try {
      cs::io::write_file(b.path, "x", 1);
      ADD_FAILURE() << b.path << ": no error";
    } catch (const cs::io::WriteError& e) {
      EXPECT_NE(std::string(e.what()).find(b.says), std::string::npos) << e.what();
    }
  }
  try {
    cs::io::rename_into_place("/nonexistent-crowdskin/a.tmp", "/nonexistent-crowdskin/a");
    ADD_FAILURE() << "no error";
  } catch (const cs::io::WriteError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent-crowdskin/a: cannot be renamed into place"), std::string::npos) << e.what();
  }
}

TEST(Json, EscapesQuotesBackslashesAndControlCharacters) {
  EXPECT_EQ(cs::io::json_escape("a\"b\\c\nd\te\x01"), "a\\\"b\\\\c\\nd\\te\\u0001");
  EXPECT_EQ(cs::io::json_escape("plain"), "plain");
}
