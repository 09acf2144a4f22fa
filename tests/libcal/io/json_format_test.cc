#include "libcal/io/json_format.h"

#include <gtest/gtest.h>

#include <array>
#include <random>

namespace calbench {
namespace {

using Json = nlohmann::json;

TEST(JsonFormat, MatrixRowsOnOneLineEach) {
  const Json j = {{"m", {{1, 0}, {0, 1}}}};
  EXPECT_EQ(FormatJson(j), "{\n  \"m\": [\n    [1, 0],\n    [0, 1]\n  ]\n}\n");
}

TEST(JsonFormat, KeyOrderThenAlphabetical) {
  const Json j = {{"b", 1}, {"a", 2}, {"version", 3}, {"c", {{"z", 1}, {"kind", 2}}}};
  constexpr std::array<std::string_view, 2> order = {"version", "kind"};
  EXPECT_EQ(FormatJson(j, order),
            "{\n  \"version\": 3,\n  \"a\": 2,\n  \"b\": 1,\n  \"c\": {\n    \"kind\": 2,\n"
            "    \"z\": 1\n  }\n}\n");
}

TEST(JsonFormat, EmptyContainersAndScalars) {
  EXPECT_EQ(FormatJson(Json::object()), "{}\n");
  EXPECT_EQ(FormatJson(Json::array()), "[]\n");
  EXPECT_EQ(FormatJson({{"a", Json::array()}, {"b", Json::object()}, {"s", "x\"y"}}),
            "{\n  \"a\": [],\n  \"b\": {},\n  \"s\": \"x\\\"y\"\n}\n");
  EXPECT_EQ(FormatJson(Json::array({Json::object(), 1})), "[\n  {},\n  1\n]\n");
}

TEST(JsonFormat, ParsesBackToTheSameValueWithExactDoubles) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1e6, 1e6);
  Json j = {{"values", Json::array()}, {"nested", {{"deep", Json::array()}}}};
  for (int i = 0; i < 200; ++i) j["values"].push_back(u(rng) * std::pow(10.0, i % 40 - 20));
  j["nested"]["deep"].push_back({{"x", -0.0}, {"y", 5e-324}, {"z", 1.7976931348623157e308}});
  const Json back = Json::parse(FormatJson(j));
  EXPECT_EQ(back, j);
  for (std::size_t i = 0; i < j["values"].size(); ++i) {
    EXPECT_EQ(back["values"][i].get<double>(), j["values"][i].get<double>());
  }
  EXPECT_TRUE(std::signbit(back["nested"]["deep"][0]["x"].get<double>()));
}

}  // namespace
}  // namespace calbench
