#pragma once
/// Typed fields of JSON objects, private to the io stage: the readers of SAMPLES' index.json,
/// transforms.json, lightfield.json and camera_path.json share them, so one kind of bad value
/// reads the same in every file. Each failure throws smoe::Error beginning with `where` (the
/// file, and the frame or block), then "field 'KEY'" and what is wrong, with the value found
/// (cut to 60 characters): "WHERE: field 'fl_x' must be a number, got \"five\"".
/// Null is missing: a key whose value is null reads as absent (optional fields may be written as
/// null), so a required one that is null is "missing field 'KEY'".
#include <nlohmann/json.hpp>

#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "smoe/core/math.h"

namespace smoe::io_detail {

/// v.dump(), cut to 60 characters (a message quotes the value, not a whole array).
std::string JsonAbbrev(const nlohmann::json& v);

/// obj[key], or nullptr when the key is absent or null. Throws when obj is not an object.
const nlohmann::json* JsonFind(const nlohmann::json& obj, const char* key, const std::string& where);
/// obj[key]; throws "missing field" when the key is absent or null.
const nlohmann::json& JsonField(const nlohmann::json& obj, const char* key, const std::string& where);

/// A finite number; `what` names the value ("WHERE: field 'KEY'", "WHERE: KEY[2]").
double JsonNumberValue(const nlohmann::json& v, const std::string& what);
/// An integer in [lo, hi] (unsigned values beyond int64 are out of range); `what` as above.
int64_t JsonIntValue(const nlohmann::json& v, const std::string& what, int64_t lo, int64_t hi);

/// Finite number at obj[key]; throws when missing or not a finite number.
double JsonNumber(const nlohmann::json& obj, const char* key, const std::string& where);
/// As JsonNumber, nullopt when the key is absent or null.
std::optional<double> JsonOptNumber(const nlohmann::json& obj, const char* key, const std::string& where);
/// Integer in [lo, hi] at obj[key]; throws when missing, not an integer or out of range.
int64_t JsonInt(const nlohmann::json& obj, const char* key, const std::string& where, int64_t lo = 0,
                int64_t hi = std::numeric_limits<int64_t>::max());
/// As JsonInt, nullopt when the key is absent or null.
std::optional<int64_t> JsonOptInt(const nlohmann::json& obj, const char* key, const std::string& where,
                                  int64_t lo = 0, int64_t hi = std::numeric_limits<int64_t>::max());
/// String at obj[key]; throws when missing or not a string.
std::string JsonString(const nlohmann::json& obj, const char* key, const std::string& where);
/// As JsonString, nullopt when the key is absent or null.
std::optional<std::string> JsonOptString(const nlohmann::json& obj, const char* key, const std::string& where);
/// Array of 3 finite numbers at obj[key].
Vec3d JsonVec3(const nlohmann::json& obj, const char* key, const std::string& where);
/// Array of non-negative integers at obj[key].
std::vector<int64_t> JsonIntArray(const nlohmann::json& obj, const char* key, const std::string& where);
/// Array of finite numbers at obj[key].
std::vector<double> JsonNumberArray(const nlohmann::json& obj, const char* key, const std::string& where);
/// Array of strings at obj[key].
std::vector<std::string> JsonStringArray(const nlohmann::json& obj, const char* key, const std::string& where);
/// 4x4 matrix from 4 rows of 4 numbers (row-major nested arrays); `where` names the value.
Mat4d JsonMatrix4(const nlohmann::json& value, const std::string& where);

}  // namespace smoe::io_detail
