// Meshes in OBJ, PLY, STL and OFF (src/scene/mesh_io.cpp): one object named by the stem,
// polygons split into triangles, normals read or area weighted, errors naming the file.
#include "smoe/scene/mesh_io.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <fstream>

#include "smoe/scene/builtin.h"
#include "test_util.h"

namespace smoe {
namespace {

// A unit square in z = 0 as one quad (two triangles), in each format's own text form.
struct Case {
  std::string name, text;
};
const std::vector<Case>& Squares() {
  static const std::vector<Case> cases = {
      {"square.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n"},
      {"square.off", "OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n"},
      {"square.ply", "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
                     "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n"
                     "4 0 1 2 3\n"},
      {"square.stl", "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 1 1 0\nendloop\n"
                     "endfacet\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 1 0\nvertex 0 1 0\nendloop\n"
                     "endfacet\nendsolid s\n"},
  };
  return cases;
}

TEST(MeshIo, EveryFormatGivesTheSquare) {
  const std::string dir = test::TempDir();
  for (const Case& c : Squares()) {
    const std::string path = dir + "/" + c.name;
    std::ofstream(path) << c.text;
    ASSERT_TRUE(IsMeshFile(path)) << c.name;
    const Scene s = LoadMeshFile(path);
    ASSERT_EQ(s.objects.size(), 1u) << c.name;
    const TriangleMesh& m = s.objects[0].mesh;
    EXPECT_EQ(s.objects[0].path, "square") << c.name;
    EXPECT_EQ(m.TriangleCount(), 2u) << c.name;
    ASSERT_EQ(m.normals.size(), m.positions.size()) << c.name;
    double area = 0;
    for (size_t t = 0; t < m.TriangleCount(); ++t) {
      const Vec3f a = m.positions[m.indices[3 * t]], b = m.positions[m.indices[3 * t + 1]], d = m.positions[m.indices[3 * t + 2]];
      const Vec3f n = (b - a).cross(d - a);
      area += 0.5 * double(n.norm());
      EXPECT_GT(n.z(), 0.f) << c.name << ": counter-clockwise seen from +z";
    }
    EXPECT_NEAR(area, 1.0, 1e-6) << c.name;
    for (const Vec3f& n : m.normals) EXPECT_NEAR(n.z(), 1.f, 1e-5f) << c.name;
    // The command line's SCENE argument reads it too.
    EXPECT_EQ(LoadSceneArgument(path).TriangleCount(), 2u) << c.name;
  }
}

TEST(MeshIo, BadFilesNameTheFile) {
  const std::string dir = test::TempDir();
  std::ofstream(dir + "/junk.ply") << "not a ply file";
  EXPECT_NE(test::ErrorOf([&] { LoadMeshFile(dir + "/junk.ply"); }).find("junk.ply: not a PLY file"), std::string::npos);
  std::ofstream(dir + "/points.obj") << "v 0 0 0\nv 1 0 0\n";
  EXPECT_NE(test::ErrorOf([&] { LoadMeshFile(dir + "/points.obj"); }).find("points.obj: the mesh has no faces"),
            std::string::npos);
  std::ofstream(dir + "/nan.off") << "OFF\n3 1 0\n0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n";
  EXPECT_NE(test::ErrorOf([&] { LoadMeshFile(dir + "/nan.off"); }).find("nan.off"), std::string::npos);
  EXPECT_NE(test::ErrorOf([&] { LoadMeshFile(dir + "/missing.stl"); }).find("missing.stl"), std::string::npos);
  const std::string fifo = dir + "/pipe.obj";
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_NE(test::ErrorOf([&] { LoadMeshFile(fifo); }).find("not a regular file"), std::string::npos);
  EXPECT_NE(test::ErrorOf([&] { LoadMeshFile(dir + "/x.txt"); }).find("not an OBJ, PLY, STL or OFF file"), std::string::npos);
}

}  // namespace
}  // namespace smoe

namespace smoe {
namespace {

// Malformed files that made OpenMesh 9.0 abort, loop forever or run out of memory (the
// reproducers are in tests/fuzz/corpus/mesh/found-*): each is refused before OpenMesh reads it,
// with the file, the line and what is wrong.
TEST(MeshIo, MalformedFilesAreRefusedBeforeOpenMeshReadsThem) {
  const std::string dir = test::TempDir();
  const std::string plyHead = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n";
  struct Bad {
    std::string name, text, expected;
  };
  for (const Bad& b : std::vector<Bad>{
           {"a.ply", plyHead + "element face 1\nproper0\nend_header\n", "line 8: unknown keyword 'proper0'"},
           {"b.ply", plyHead + "element face 1\nproperty list uchar intx vertex_indices\nend_header\n", "line 8: 'property TYPE NAME'"},
           {"c.ply", "ply\nformat binary_little_endian z.0\nelement vertex 1\nproperty float x\nend_header\n", "1.0"},
           {"d.ply", "ply\nformat ascii 1.0\nproperty float x\nend_header\n", "a property before any element"},
           {"e.ply", plyHead + "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n",
            "index 7 names no vertex"},
           {"f.ply", plyHead + "end_header\n0 0 0\n1 0\n", "the PLY data ends in vertex 1"},
           {"g.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf /1/1 2 3\n", "line 4: '/1/1' is not a vertex reference"},
           {"h.obj", "v 0 0 0\nv 1 0 0\nf 1 2 3\n", "line 3: reference '3' names vertex 3 of 2"},
           {"i.obj", "v 0 0 nan\n", "line 1: 'nan' is not a finite number"},
           {"j.off", "OFF 0 0\v0 1 0\n", "control character 11"},
           {"k.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", "face 0: '3' is not a vertex index below 3"},
           {"l.stl", "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nendloop\n", "'endloop' out of place"},
       }) {
    const std::string path = dir + "/" + b.name;
    std::ofstream(path, std::ios::binary) << b.text;
    const std::string e = test::ErrorOf([&] { LoadMeshFile(path); });
    EXPECT_NE(e.find(path), std::string::npos) << b.name << ": " << e;
    EXPECT_NE(e.find(b.expected), std::string::npos) << b.name << ": " << e;
  }
}

}  // namespace
}  // namespace smoe
