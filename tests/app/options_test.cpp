// The option-value parsers the CLI and the tools share.
#include "app/options.h"

#include <gtest/gtest.h>

#include <stdexcept>

using namespace cs::app;

TEST(Options, ListsMethodsAndNumbers) {
  EXPECT_EQ(split_list("a,b,,c"), (std::vector<std::string>{"a", "b", "", "c"}));
  EXPECT_EQ(split_list(""), (std::vector<std::string>{""}));
  EXPECT_EQ(parse_methods("all"), cs::skin::all_methods());
  EXPECT_EQ(parse_methods("dlb,lbs,dlb"), (std::vector<cs::skin::Method>{cs::skin::Method::kDlb, cs::skin::Method::kLbs}));
  EXPECT_THROW(parse_methods("dlb,"), std::invalid_argument);
  EXPECT_EQ(parse_numbers("--view", "30,-15.5", 2), (std::vector<double>{30, -15.5}));
  EXPECT_THROW(parse_numbers("--view", "30", 2), std::invalid_argument);
  EXPECT_THROW(parse_numbers("--time", "1,inf", 0), std::invalid_argument);
  EXPECT_DOUBLE_EQ(parse_fraction("--blend-limit", "0.05"), 0.05);
  for (const char* bad : {"0", "-0.1", "1.5", "x", ""}) EXPECT_THROW(parse_fraction("--blend-limit", bad), std::invalid_argument) << bad;
}

TEST(Options, FramesShardsSizesAndPictureNames) {
  EXPECT_EQ(parse_frame_range("3:7"), (std::pair<std::int64_t, std::int64_t>{3, 7}));
  EXPECT_EQ(parse_frame_range("5"), (std::pair<std::int64_t, std::int64_t>{0, 5}));
  for (const char* bad : {"7:3", "3:3", "a:b", "0", "-1:2", ""}) EXPECT_THROW(parse_frame_range(bad), std::invalid_argument) << bad;
  EXPECT_EQ(parse_shard("1/3"), (std::pair<std::uint32_t, std::uint32_t>{1, 3}));
  for (const char* bad : {"3/3", "1", "1/0", "x/2"}) EXPECT_THROW(parse_shard(bad), std::invalid_argument) << bad;
  EXPECT_EQ(parse_size("640x480"), (std::pair<int, int>{640, 480}));
  for (const char* bad : {"10x10", "640", "640x9000"}) EXPECT_THROW(parse_size(bad), std::invalid_argument) << bad;
  EXPECT_NO_THROW(require_png_name("a/b.PNG"));
  for (const char* bad : {"a.jpg", "png", "a.png.txt"}) EXPECT_THROW(require_png_name(bad), std::invalid_argument) << bad;
}
