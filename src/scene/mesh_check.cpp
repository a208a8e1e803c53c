// Strict pre-checks of mesh files for OpenMesh's readers (conventions in mesh_check.h). Serial.
#include "mesh_check.h"

#include <algorithm>
#include <cctype>
#include <iterator>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

#include "smoe/core/error.h"

namespace smoe::mesh_check {
namespace {
namespace fs = std::filesystem;

constexpr size_t kMaxLine = 1 << 16;  // longer lines are not meshes

std::vector<std::string> Words(const std::string& line) {
  std::vector<std::string> w;
  std::istringstream in(line);
  for (std::string s; in >> s;) w.push_back(s);
  return w;
}

bool Finite(const std::string& s, double* out = nullptr) {
  if (s.empty()) return false;
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (end != s.c_str() + s.size() || !std::isfinite(v)) return false;
  if (out) *out = v;
  return true;
}

bool Integer(const std::string& s, long long& v) {
  if (s.empty() || s.size() > 18) return false;
  size_t i = s[0] == '-' || s[0] == '+' ? 1 : 0;
  if (i == s.size()) return false;
  for (size_t k = i; k < s.size(); ++k)
    if (!std::isdigit(static_cast<unsigned char>(s[k]))) return false;
  v = std::stoll(s);
  return true;
}

bool IsWord(const std::string& s) {
  for (unsigned char c : s)
    if (!std::isalnum(c) && c != '_') return false;
  return !s.empty();
}

uint64_t FileSize(const std::string& path) {
  std::error_code ec;
  const auto n = fs::file_size(path, ec);
  return ec ? 0 : uint64_t(n);
}

// Reads the lines of a text file; throws naming the line when one is too long or holds a NUL.
class Lines {
 public:
  explicit Lines(const std::string& path) : path_(path), in_(path, std::ios::binary) {
    if (!in_) throw Error("{}: cannot open the file", path);
  }
  bool Next(std::string& line) {
    if (!std::getline(in_, line)) return false;
    ++number_;
    if (line.size() > kMaxLine) throw Error("{}: line {} is longer than {} characters", path_, number_, kMaxLine);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    // Only tabs among the control characters: the readers split words differently on others.
    for (unsigned char c : line)
      if (c < ' ' && c != '\t')
        throw Error("{}: line {} holds control character {} (a binary file?)", path_, number_, int(c));
    return true;
  }
  int Number() const { return number_; }
  /// Bytes of the file consumed so far (the start of the next line).
  std::streamoff Offset() { return in_.tellg(); }

 private:
  std::string path_;
  std::ifstream in_;
  int number_ = 0;
};

}  // namespace

void CheckObj(const std::string& path) {
  Lines lines(path);
  long long counts[3] = {0, 0, 0};  // v, vt, vn
  std::string line;
  while (lines.Next(line)) {
    const size_t hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    const std::vector<std::string> w = Words(line);
    if (w.empty()) continue;
    const std::string& key = w[0];
    const int n = lines.Number();
    const auto numbers = [&](size_t lo, size_t hi) {
      if (w.size() - 1 < lo || w.size() - 1 > hi)
        throw Error("{}: line {}: '{}' needs {} to {} numbers, not {}", path, n, key, lo, hi, w.size() - 1);
      for (size_t i = 1; i < w.size(); ++i)
        if (!Finite(w[i])) throw Error("{}: line {}: '{}' is not a finite number", path, n, w[i].substr(0, 40));
    };
    if (key == "v") {
      numbers(3, 7);  // x y z [w] or x y z r g b (a common extension)
      ++counts[0];
    } else if (key == "vt") {
      numbers(1, 3);
      ++counts[1];
    } else if (key == "vn") {
      numbers(3, 3);
      ++counts[2];
    } else if (key == "f" || key == "l") {
      const size_t least = key == "f" ? 3 : 2;
      if (w.size() - 1 < least) throw Error("{}: line {}: '{}' needs at least {} vertices", path, n, key, least);
      for (size_t i = 1; i < w.size(); ++i) {
        // v, v/vt, v//vn or v/vt/vn: the vertex index is required, the others optional.
        std::vector<std::string> parts;
        std::stringstream ref(w[i]);
        for (std::string p; std::getline(ref, p, '/');) parts.push_back(p);
        if (!w[i].empty() && w[i].back() == '/') parts.push_back("");
        if (parts.empty() || parts.size() > 3 || parts[0].empty())
          throw Error("{}: line {}: '{}' is not a vertex reference v[/vt][/vn]", path, n, w[i].substr(0, 40));
        for (size_t k = 0; k < parts.size(); ++k) {
          if (parts[k].empty()) continue;
          long long idx = 0;
          if (!Integer(parts[k], idx) || idx == 0)
            throw Error("{}: line {}: '{}' is not a vertex reference v[/vt][/vn]", path, n, w[i].substr(0, 40));
          const long long resolved = idx > 0 ? idx : counts[k] + 1 + idx;
          if (resolved < 1 || resolved > counts[k])
            throw Error("{}: line {}: reference '{}' names {} {} of {} defined so far", path, n, w[i].substr(0, 40),
                        k == 0 ? "vertex" : k == 1 ? "texture coordinate" : "normal", idx, counts[k]);
        }
      }
    } else if (key == "mtllib") {
      for (size_t i = 1; i < w.size(); ++i) {
        const fs::path m = fs::path(path).parent_path() / w[i];
        std::error_code ec;
        if (fs::exists(m, ec) && !fs::is_regular_file(m, ec))
          throw Error("{}: line {}: material library '{}' is not a regular file", path, n, w[i]);
      }
    } else if (!IsWord(key)) {
      throw Error("{}: line {}: '{}' is not an OBJ keyword", path, n, key.substr(0, 40));
    }
  }
}

namespace {
struct PlyProperty {
  bool list = false;
  std::string countType, type, name;
};
struct PlyElement {
  std::string name;
  long long count = 0;
  std::vector<PlyProperty> properties;
};

int PlyTypeBytes(const std::string& t) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "int" || t == "uint" || t == "int32" || t == "uint32" || t == "float" || t == "float32") return 4;
  if (t == "double" || t == "float64") return 8;
  return 0;
}
bool PlyIntegerType(const std::string& t) { return PlyTypeBytes(t) > 0 && t.find("float") == std::string::npos && t != "double"; }

// One binary value of type t at p (little or big endian) as a double.
double PlyBinaryValue(const unsigned char* p, const std::string& t, bool big) {
  const int n = PlyTypeBytes(t);
  unsigned char b[8];
  for (int i = 0; i < n; ++i) b[i] = big ? p[n - 1 - i] : p[i];
  if (t == "float" || t == "float32") {
    float f;
    std::memcpy(&f, b, 4);
    return f;
  }
  if (t == "double" || t == "float64") {
    double d;
    std::memcpy(&d, b, 8);
    return d;
  }
  uint64_t u = 0;
  for (int i = n - 1; i >= 0; --i) u = u << 8 | b[i];
  const bool isSigned = t[0] != 'u';
  if (isSigned && n < 8 && (u >> (8 * n - 1)) & 1) return double(int64_t(u) - (int64_t(1) << (8 * n)));
  return double(u);
}
}  // namespace

void CheckPly(const std::string& path) {
  Lines lines(path);
  const uint64_t size = FileSize(path);
  std::string line;
  std::string format;
  std::vector<PlyElement> elements;
  bool ended = false;
  while (!ended && lines.Next(line)) {
    const std::vector<std::string> w = Words(line);
    const int n = lines.Number();
    const std::string key = w.empty() ? "" : w[0];
    if (n == 1) {
      if (key != "ply" || w.size() != 1) throw Error("{}: not a PLY file (the first line must be 'ply')", path);
      continue;
    }
    if (key == "end_header") {
      if (format.empty() || elements.empty()) throw Error("{}: the PLY header needs a format line and at least one element", path);
      ended = true;
    } else if (key == "format") {
      // OpenMesh crashes on a property before any element (a null element) and loops forever on
      // a version it cannot parse (1.0 is the only one there is): order and values are checked.
      if (!format.empty() || !elements.empty()) throw Error("{}: PLY header line {}: one format line, before the elements", path, n);
      if (w.size() != 3 || (w[1] != "ascii" && w[1] != "binary_little_endian" && w[1] != "binary_big_endian") ||
          w[2] != "1.0")
        throw Error("{}: PLY header line {}: format must be ascii, binary_little_endian or binary_big_endian 1.0", path, n);
      format = w[1];
    } else if (key == "element") {
      if (format.empty()) throw Error("{}: PLY header line {}: an element before the format line", path, n);
      PlyElement e;
      if (w.size() != 3 || !IsWord(w[1]) || !Integer(w[2], e.count) || e.count < 0)
        throw Error("{}: PLY header line {}: 'element NAME COUNT' with a count >= 0", path, n);
      // Each element takes at least one byte: a count beyond that is a corrupt header that would
      // make the reader allocate for nothing.
      if (uint64_t(e.count) > size) throw Error("{}: PLY header line {}: {} {} elements cannot fit in a file of {} bytes", path, n, e.count, w[1], size);
      e.name = w[1];
      elements.push_back(e);
    } else if (key == "property") {
      if (elements.empty()) throw Error("{}: PLY header line {}: a property before any element", path, n);
      // OpenMesh loops forever on a type it does not know, as on an unknown keyword.
      PlyProperty p;
      const bool scalar = w.size() == 3 && w[1] != "list" && PlyTypeBytes(w[1]) > 0 && IsWord(w[2]);
      const bool list = w.size() == 5 && w[1] == "list" && PlyIntegerType(w[2]) && PlyTypeBytes(w[3]) > 0 && IsWord(w[4]);
      if (!scalar && !list)
        throw Error("{}: PLY header line {}: 'property TYPE NAME' or 'property list COUNT_TYPE TYPE NAME' with types "
                    "such as uchar, int, float",
                    path, n);
      p.list = list;
      p.countType = list ? w[2] : "";
      p.type = list ? w[3] : w[1];
      p.name = w.back();
      elements.back().properties.push_back(p);
    } else if (key != "comment" && key != "obj_info") {
      throw Error("{}: PLY header line {}: unknown keyword '{}'", path, n, key.substr(0, 40));
    }
  }
  if (!ended) throw Error("{}: the PLY header has no end_header line", path);

  // The body, element by element (OpenMesh 9.0 runs out of memory on some malformed ones): every
  // value present and a number, list lengths below 2^20, face indices naming vertices.
  long long vertices = 0;
  for (const auto& e : elements)
    if (e.name == "vertex") vertices = e.count;
  const bool ascii = format == "ascii", big = format == "binary_big_endian";
  std::ifstream in(path, std::ios::binary);
  in.seekg(lines.Offset());
  const std::string body((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::istringstream text(ascii ? body : std::string());
  size_t at = 0;  // binary: byte offset in body
  const auto value = [&](const std::string& type, const PlyElement& e, long long item) -> double {
    if (ascii) {
      std::string t;
      double v = 0;
      if (!(text >> t)) throw Error("{}: the PLY data ends in {} {}", path, e.name, item);
      if (!Finite(t, &v)) throw Error("{}: PLY {} {}: '{}' is not a finite number", path, e.name, item, t.substr(0, 40));
      return v;
    }
    const int n = PlyTypeBytes(type);
    if (at + n > body.size()) throw Error("{}: the PLY data ends in {} {} (truncated file)", path, e.name, item);
    const double v = PlyBinaryValue(reinterpret_cast<const unsigned char*>(body.data()) + at, type, big);
    at += n;
    return v;
  };
  for (const auto& e : elements) {
    for (long long item = 0; item < e.count; ++item) {
      for (const auto& p : e.properties) {
        if (!p.list) {
          (void)value(p.type, e, item);
          continue;
        }
        const double count = value(p.countType, e, item);
        if (!(count >= 0 && count < (1 << 20) && count == std::floor(count)))
          throw Error("{}: PLY {} {}: list length {} is not an integer in [0, 2^20)", path, e.name, item, count);
        const bool indices = e.name == "face" && (p.name == "vertex_indices" || p.name == "vertex_index");
        for (int k = 0; k < int(count); ++k) {
          const double v = value(p.type, e, item);
          if (indices && !(v >= 0 && v < double(vertices) && v == std::floor(v)))
            throw Error("{}: PLY face {}: index {} names no vertex (there are {})", path, item, v, vertices);
        }
      }
    }
  }
}

void CheckStl(const std::string& path) {
  const uint64_t size = FileSize(path);
  std::ifstream in(path, std::ios::binary);
  char header[84] = {};
  in.read(header, 84);
  if (in.gcount() == 84) {
    const uint32_t n = uint32_t(uint8_t(header[80])) | uint32_t(uint8_t(header[81])) << 8 |
                       uint32_t(uint8_t(header[82])) << 16 | uint32_t(uint8_t(header[83])) << 24;
    if (size == 84 + 50 * uint64_t(n)) return;  // binary: the size matches the count
  }
  in.close();
  Lines lines(path);
  std::string line;
  enum { kStart, kSolid, kFacet, kLoop, kEndLoop, kEnd } at = kStart;
  int vertices = 0;
  while (lines.Next(line)) {
    const std::vector<std::string> w = Words(line);
    if (w.empty()) continue;
    const int n = lines.Number();
    const std::string& key = w[0];
    const auto bad = [&]() -> Error {
      return Error("{}: line {}: '{}' out of place in an ASCII STL (binary files must be 84 + 50 n bytes long)", path, n,
                   key.substr(0, 40));
    };
    if (at == kStart) {
      if (key != "solid") throw Error("{}: neither a binary STL (84 + 50 n bytes) nor an ASCII one ('solid ...')", path);
      at = kSolid;
    } else if (key == "facet") {
      if (at != kSolid || w.size() != 5 || w[1] != "normal" || !Finite(w[2]) || !Finite(w[3]) || !Finite(w[4])) throw bad();
      at = kFacet;
    } else if (key == "outer") {
      if (at != kFacet || w.size() != 2 || w[1] != "loop") throw bad();
      at = kLoop, vertices = 0;
    } else if (key == "vertex") {
      if (at != kLoop || w.size() != 4 || !Finite(w[1]) || !Finite(w[2]) || !Finite(w[3]) || ++vertices > 3) throw bad();
    } else if (key == "endloop") {
      if (at != kLoop || vertices != 3) throw bad();
      at = kEndLoop;
    } else if (key == "endfacet") {
      if (at != kEndLoop) throw bad();
      at = kSolid;
    } else if (key == "endsolid") {
      if (at != kSolid) throw bad();
      at = kEnd;
    } else {
      throw bad();
    }
  }
  if (at != kEnd) throw Error("{}: the ASCII STL ends before 'endsolid'", path);
}

void CheckOff(const std::string& path) {
  Lines lines(path);
  const uint64_t size = FileSize(path);
  std::string line;
  std::vector<std::string> tokens;
  std::vector<int> tokenLine;
  // Comments (#) and blank lines aside, OFF is a stream of tokens.
  while (lines.Next(line)) {
    const size_t hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    for (auto& t : Words(line)) tokens.push_back(t), tokenLine.push_back(lines.Number());
  }
  size_t at = 0;
  const auto next = [&](const char* what) -> const std::string& {
    if (at >= tokens.size()) throw Error("{}: the file ends before {}", path, what);
    return tokens[at++];
  };
  std::string head = next("the OFF header");
  if (at < tokens.size() && tokenLine[at] == tokenLine[0])
    throw Error("{}: line {}: the OFF header word stands alone on its line", path, tokenLine[0]);
  // [ST][C][N][4][n]OFF: texture coordinates, colours and normals add numbers per vertex.
  const size_t off = head.rfind("OFF");
  if (off == std::string::npos || off + 3 != head.size() || head.find("BINARY") != std::string::npos)
    throw Error("{}: the first word must be an ASCII OFF header (OFF, COFF, NOFF, STOFF, ...), not '{}'", path, head.substr(0, 40));
  const std::string prefix = head.substr(0, off);
  if (prefix.find('4') != std::string::npos || prefix.find('n') != std::string::npos)
    throw Error("{}: 4-D and n-D OFF files are not meshes in space", path);
  size_t perVertex = 3;
  if (prefix.find("ST") != std::string::npos) perVertex += 2;
  if (prefix.find('N') != std::string::npos) perVertex += 3;
  const bool colour = prefix.find('C') != std::string::npos;
  long long nv = 0, nf = 0, ne = 0;
  if (!Integer(next("the vertex count"), nv) || !Integer(next("the face count"), nf) || !Integer(next("the edge count"), ne) ||
      nv < 0 || nf < 0 || ne < 0)
    throw Error("{}: the OFF counts 'VERTICES FACES EDGES' must be integers >= 0", path);
  if (uint64_t(nv) > size / 2 || uint64_t(nf) > size / 2)
    throw Error("{}: {} vertices and {} faces cannot fit in a file of {} bytes", path, nv, nf, size);
  for (long long v = 0; v < nv; ++v) {
    for (size_t k = 0; k < perVertex; ++k)
      if (!Finite(next("every vertex")))
        throw Error("{}: line {}: vertex {}: '{}' is not a finite number", path, tokenLine[at - 1], v, tokens[at - 1].substr(0, 40));
    // A colour is 3 or 4 numbers (or a colour-map index) up to the next line: skip what remains
    // on the vertex's line.
    if (colour)
      while (at < tokens.size() && tokenLine[at] == tokenLine[at - 1]) ++at;
  }
  for (long long f = 0; f < nf; ++f) {
    long long k = 0;
    if (!Integer(next("every face"), k) || k < 3 || k > 1000000)
      throw Error("{}: line {}: face {} must start with its vertex count (3 or more)", path, tokenLine[at - 1], f);
    const int faceLine = tokenLine[at - 1];
    for (long long i = 0; i < k; ++i) {
      long long idx = 0;
      if (!Integer(next("every face's indices"), idx) || idx < 0 || idx >= nv)
        throw Error("{}: line {}: face {}: '{}' is not a vertex index below {}", path, faceLine, f, tokens[at - 1].substr(0, 40), nv);
    }
    // A face colour may follow on its line.
    while (at < tokens.size() && tokenLine[at] == faceLine) ++at;
  }
}

}  // namespace smoe::mesh_check
