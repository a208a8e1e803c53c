#pragma once
// Strict checks of OBJ, PLY, STL and OFF files before OpenMesh reads them (private to the scene
// stage; src/scene/mesh_io.cpp calls them). OpenMesh 9.0's readers assert (abort), loop forever
// or read far past their data on malformed files (found by tests/fuzz/mesh_fuzz.cpp); a file
// that passes here is well formed in the structure those readers rely on, and one that does
// not gets smoe::Error naming the file, the line and what is wrong.
#include <string>

namespace smoe::mesh_check {

/// OBJ (Wavefront): every v has 3 or 4 finite numbers (vt 1-3, vn 3); every f has at least 3
/// and every l at least 2 references v[/vt][/vn] whose indices (1-based, negative = relative)
/// name elements defined before the line; keywords are words; an mtllib that exists must be a
/// regular file.
void CheckObj(const std::string& path);
/// PLY: "ply", then only the header keywords of the format up to end_header (Turk 1994,
/// paulbourke.net/dataformats/ply), element counts no larger than the file could hold.
void CheckPly(const std::string& path);
/// STL: binary when the size is 84 + 50 n for the triangle count n in its header; else ASCII
/// with solid / facet normal / outer loop / 3 x vertex / endloop / endfacet / endsolid.
void CheckStl(const std::string& path);
/// OFF (ASCII; [ST][C][N][4]OFF header): vertex and face counts, every face n >= 3 indices below
/// the vertex count, every coordinate finite.
void CheckOff(const std::string& path);

}  // namespace smoe::mesh_check
