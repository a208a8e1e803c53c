// The JSON field readers of the io stage (src/io/json_fields.h): one wording per kind of bad
// value, the value found in the message, and null read as missing.
#include "io/json_fields.h"

#include <gtest/gtest.h>

#include "smoe/core/error.h"
#include "test_util.h"

namespace smoe::io_detail {
namespace {
using nlohmann::json;
using test::ErrorOf;

const json kObject = json::parse(R"({"n": 2.5, "i": 7, "s": "text", "v": [1, 2, 3], "null": null,
  "ints": [0, 4], "strings": ["a", "b"], "bad": [1, "x"], "neg": [-1], "huge": 18446744073709551615})");

TEST(JsonFields, ReadTheTypedValues) {
  EXPECT_EQ(JsonNumber(kObject, "n", "F"), 2.5);
  EXPECT_EQ(JsonNumber(kObject, "i", "F"), 7.0);
  EXPECT_EQ(JsonInt(kObject, "i", "F"), 7);
  EXPECT_EQ(JsonString(kObject, "s", "F"), "text");
  EXPECT_EQ(JsonVec3(kObject, "v", "F"), Vec3d(1, 2, 3));
  EXPECT_EQ(JsonIntArray(kObject, "ints", "F"), (std::vector<int64_t>{0, 4}));
  EXPECT_EQ(JsonNumberArray(kObject, "v", "F"), (std::vector<double>{1, 2, 3}));
  EXPECT_EQ(JsonStringArray(kObject, "strings", "F"), (std::vector<std::string>{"a", "b"}));
  EXPECT_EQ(JsonMatrix4(json::parse("[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]"), "M"), Mat4d::Identity());
}

TEST(JsonFields, NullIsMissing) {
  EXPECT_EQ(JsonFind(kObject, "null", "F"), nullptr);
  EXPECT_EQ(JsonFind(kObject, "absent", "F"), nullptr);
  EXPECT_NE(JsonFind(kObject, "n", "F"), nullptr);
  EXPECT_FALSE(JsonOptNumber(kObject, "null", "F"));
  EXPECT_FALSE(JsonOptInt(kObject, "null", "F"));
  EXPECT_FALSE(JsonOptString(kObject, "null", "F"));
  EXPECT_EQ(*JsonOptString(kObject, "s", "F"), "text");
  EXPECT_EQ(ErrorOf([] { JsonNumber(kObject, "null", "F"); }), "F: missing field 'null'");
  EXPECT_EQ(ErrorOf([] { JsonString(kObject, "absent", "F"); }), "F: missing field 'absent'");
}

TEST(JsonFields, OneWordingPerFailureNamingTheValue) {
  EXPECT_EQ(ErrorOf([] { JsonNumber(kObject, "s", "F"); }), "F: field 's' must be a number, got \"text\"");
  EXPECT_EQ(ErrorOf([] { JsonInt(kObject, "n", "F"); }), "F: field 'n' must be an integer, got 2.5");
  EXPECT_EQ(ErrorOf([] { JsonInt(kObject, "i", "F", 0, 5); }), "F: field 'i' = 7 is out of range [0, 5]");
  EXPECT_EQ(ErrorOf([] { JsonInt(kObject, "huge", "F"); }),
            "F: field 'huge' = 18446744073709551615 is out of range [0, 9223372036854775807]");
  EXPECT_EQ(ErrorOf([] { JsonString(kObject, "i", "F"); }), "F: field 'i' must be a string, got 7");
  EXPECT_EQ(ErrorOf([] { JsonVec3(kObject, "ints", "F"); }), "F: field 'ints' must be an array of 3 numbers, got [0,4]");
  EXPECT_EQ(ErrorOf([] { JsonNumberArray(kObject, "bad", "F"); }), "F: bad[1] must be a number, got \"x\"");
  EXPECT_EQ(ErrorOf([] { JsonIntArray(kObject, "neg", "F"); }),
            "F: neg[0] = -1 is out of range [0, 9223372036854775807]");
  EXPECT_EQ(ErrorOf([] { JsonStringArray(kObject, "s", "F"); }), "F: field 's' must be an array of strings, got \"text\"");
  EXPECT_EQ(ErrorOf([] { JsonFind(json::array(), "k", "F"); }), "F: must be a JSON object");
  EXPECT_EQ(ErrorOf([] { JsonMatrix4(json::parse("[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,true,1]]"), "M"); }),
            "M: matrix element [3][2] must be a number, got true");
  // Long values are cut: the message quotes the start of an array, not all of it.
  const json longArray = {{"a", std::vector<int>(100, 1)}};
  const std::string e = ErrorOf([&] { JsonNumber(longArray, "a", "F"); });
  EXPECT_LT(e.size(), 110u) << e;
  EXPECT_NE(e.find("..."), std::string::npos) << e;
}

}  // namespace
}  // namespace smoe::io_detail
