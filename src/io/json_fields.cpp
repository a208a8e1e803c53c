// Typed JSON fields for the io readers (json_fields.h): in, a parsed nlohmann::json value and
// the place it came from; out, the value as a smoe type, or smoe::Error naming the place, the
// field and the value found.
#include "json_fields.h"

#include <cmath>

#include <fmt/format.h>

#include "smoe/core/error.h"

namespace smoe::io_detail {
using nlohmann::json;

namespace {

std::string FieldWhat(const std::string& where, const char* key) { return fmt::format("{}: field '{}'", where, key); }
std::string ElementWhat(const std::string& where, const char* key, size_t i) {
  return fmt::format("{}: {}[{}]", where, key, i);
}

// The elements of an array at obj[key], each read by `read` with its name "WHERE: KEY[i]".
template <typename T, typename Read>
std::vector<T> JsonArray(const json& obj, const char* key, const std::string& where, const char* ofWhat, Read read) {
  const json& v = JsonField(obj, key, where);
  if (!v.is_array()) throw Error("{} must be an array of {}, got {}", FieldWhat(where, key), ofWhat, JsonAbbrev(v));
  std::vector<T> r;
  for (size_t i = 0; i < v.size(); ++i) r.push_back(read(v[i], ElementWhat(where, key, i)));
  return r;
}

}  // namespace

std::string JsonAbbrev(const json& v) {
  std::string s = v.dump();
  return s.size() > 60 ? s.substr(0, 57) + "..." : s;
}

const json* JsonFind(const json& obj, const char* key, const std::string& where) {
  if (!obj.is_object()) throw Error("{}: must be a JSON object", where);
  const auto it = obj.find(key);
  return it == obj.end() || it->is_null() ? nullptr : &*it;
}

const json& JsonField(const json& obj, const char* key, const std::string& where) {
  const json* v = JsonFind(obj, key, where);
  if (!v) throw Error("{}: missing field '{}'", where, key);
  return *v;
}

double JsonNumberValue(const json& v, const std::string& what) {
  if (!v.is_number()) throw Error("{} must be a number, got {}", what, JsonAbbrev(v));
  const double x = v.get<double>();
  if (!std::isfinite(x)) throw Error("{} must be finite", what);
  return x;
}

int64_t JsonIntValue(const json& v, const std::string& what, int64_t lo, int64_t hi) {
  if (!v.is_number_integer()) throw Error("{} must be an integer, got {}", what, JsonAbbrev(v));
  // Unsigned values beyond int64 do not fit: out of range rather than wrapped.
  if (v.is_number_unsigned() && v.get<uint64_t>() > uint64_t(std::numeric_limits<int64_t>::max()))
    throw Error("{} = {} is out of range [{}, {}]", what, v.dump(), lo, hi);
  const int64_t x = v.get<int64_t>();
  if (x < lo || x > hi) throw Error("{} = {} is out of range [{}, {}]", what, x, lo, hi);
  return x;
}

double JsonNumber(const json& obj, const char* key, const std::string& where) {
  return JsonNumberValue(JsonField(obj, key, where), FieldWhat(where, key));
}

std::optional<double> JsonOptNumber(const json& obj, const char* key, const std::string& where) {
  if (!JsonFind(obj, key, where)) return std::nullopt;
  return JsonNumber(obj, key, where);
}

int64_t JsonInt(const json& obj, const char* key, const std::string& where, int64_t lo, int64_t hi) {
  return JsonIntValue(JsonField(obj, key, where), FieldWhat(where, key), lo, hi);
}

std::optional<int64_t> JsonOptInt(const json& obj, const char* key, const std::string& where, int64_t lo, int64_t hi) {
  if (!JsonFind(obj, key, where)) return std::nullopt;
  return JsonInt(obj, key, where, lo, hi);
}

std::string JsonString(const json& obj, const char* key, const std::string& where) {
  const json& v = JsonField(obj, key, where);
  if (!v.is_string()) throw Error("{} must be a string, got {}", FieldWhat(where, key), JsonAbbrev(v));
  return v.get<std::string>();
}

std::optional<std::string> JsonOptString(const json& obj, const char* key, const std::string& where) {
  if (!JsonFind(obj, key, where)) return std::nullopt;
  return JsonString(obj, key, where);
}

Vec3d JsonVec3(const json& obj, const char* key, const std::string& where) {
  const json& v = JsonField(obj, key, where);
  if (!v.is_array() || v.size() != 3)
    throw Error("{} must be an array of 3 numbers, got {}", FieldWhat(where, key), JsonAbbrev(v));
  Vec3d r;
  for (int i = 0; i < 3; ++i) r[i] = JsonNumberValue(v[size_t(i)], ElementWhat(where, key, size_t(i)));
  return r;
}

std::vector<int64_t> JsonIntArray(const json& obj, const char* key, const std::string& where) {
  return JsonArray<int64_t>(obj, key, where, "integers", [](const json& v, const std::string& what) {
    return JsonIntValue(v, what, 0, std::numeric_limits<int64_t>::max());
  });
}

std::vector<double> JsonNumberArray(const json& obj, const char* key, const std::string& where) {
  return JsonArray<double>(obj, key, where, "numbers", JsonNumberValue);
}

std::vector<std::string> JsonStringArray(const json& obj, const char* key, const std::string& where) {
  return JsonArray<std::string>(obj, key, where, "strings", [](const json& v, const std::string& what) {
    if (!v.is_string()) throw Error("{} must be a string, got {}", what, JsonAbbrev(v));
    return v.get<std::string>();
  });
}

Mat4d JsonMatrix4(const json& value, const std::string& where) {
  if (!value.is_array() || value.size() != 4)
    throw Error("{}: expected a 4x4 matrix (4 rows of 4 numbers), got {}", where, JsonAbbrev(value));
  Mat4d m;
  for (int r = 0; r < 4; ++r) {
    const json& row = value[size_t(r)];
    if (!row.is_array() || row.size() != 4)
      throw Error("{}: row {} of the 4x4 matrix must hold 4 numbers, got {}", where, r, JsonAbbrev(row));
    for (int c = 0; c < 4; ++c)
      m(r, c) = JsonNumberValue(row[size_t(c)], fmt::format("{}: matrix element [{}][{}]", where, r, c));
  }
  return m;
}

}  // namespace smoe::io_detail
