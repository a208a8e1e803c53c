#pragma once
/// Procedural triangle meshes for the built-in scenes and for tests. Every shape is built in
/// its own local frame centred at the origin and placed with TransformMesh. Conventions shared
/// by all shapes: counter-clockwise front faces (glTF), unit vertex normals on the outside
/// (the side the winding faces), TEXCOORD_0 in uv0 with v growing downwards in the image
/// (glTF's convention, v = 0 at the top row), uv1 empty, and triangleMaterial filled with -1
/// (set it with SetMaterial). Parameters out of range throw smoe::Error naming the shape,
/// the parameter and its value. Outputs depend only on the arguments (no randomness).
#include <vector>

#include "smoe/core/math.h"
#include "smoe/scene/scene.h"

namespace smoe {

/// Sphere of `radius` about +Y: nSegments (>= 3) around, nRings (>= 2) from pole to pole;
/// 2 * nSegments * (nRings - 1) triangles; u = longitude / 2pi (x = cos, z = -sin), v = colatitude / pi.
TriangleMesh MakeUvSphere(float radius, int nSegments, int nRings);

/// Icosahedron subdivided `level` times (0..6) and projected onto the sphere: 20 * 4^level
/// triangles, 10 * 4^level + 2 vertices, normals radial; no texture coordinates (uv0 empty).
TriangleMesh MakeIcosphere(float radius, int level);

/// Box with edge lengths size (all > 0) centred at the origin, each face split into nDiv x nDiv
/// quads (>= 1): 12 * nDiv^2 triangles, flat face normals, each face's uv covering [0,1]^2
/// (the +Y face has u along +X and v along +Z).
TriangleMesh MakeBox(const Vec3f& size, int nDiv = 1);

/// Plane y = 0 facing +Y: x in [-sizeX/2, sizeX/2], z in [-sizeZ/2, sizeZ/2], nx * nz quads
/// (2 nx nz triangles); u = uvScale.x at +X edge (0 at -X), v = uvScale.y at +Z edge (0 at -Z),
/// so uvScale > 1 repeats a texture whose sampler wraps (glTF's default).
TriangleMesh MakePlane(float sizeX, float sizeZ, int nx, int nz, const Vec2f& uvScale = Vec2f::Ones());

/// Cylinder of `radius` along Y, y in [-height/2, height/2]: nSegments (>= 3) around and nRows (>= 1)
/// along the side (2 nSegments nRows triangles), plus two flat caps of nSegments triangles each
/// when capped (separate vertices, so normals stay sharp). Side u = angle / 2pi, v = 0 at the top;
/// caps use the planar map (0.5 + 0.5 x / r, 0.5 + 0.5 z / r).
TriangleMesh MakeCylinder(float radius, float height, int nSegments, int nRows = 1, bool capped = true);

/// Torus about +Y (ring in the XZ plane): majorRadius > minorRadius > 0, nMajor (>= 3) segments
/// along the ring, nMinor (>= 3) around the tube; 2 nMajor nMinor triangles; u along the ring, v around the tube.
TriangleMesh MakeTorus(float majorRadius, float minorRadius, int nMajor, int nMinor);

/// Tube of circular cross-section (radius > 0, nSegments >= 3 around) swept along an open polyline
/// (>= 2 points, no zero-length or reversing segment) with rotation-minimising frames; flat caps
/// at both ends when capped. 2 nSegments (n - 1) side triangles (+ 2 nSegments with caps);
/// u around the tube, v = arc length fraction along the path.
TriangleMesh MakeTube(const std::vector<Vec3f>& path, float radius, int nSegments, bool capped = true);

/// Thin capped rod from a to b (a != b): MakeTube of nRows + 1 evenly spaced points.
TriangleMesh MakeRod(const Vec3f& a, const Vec3f& b, float radius, int nSegments, int nRows = 1);

/// Open curved sheet: the part of a cylinder of `radius` about +Y spanning angleRad (0, 2pi)
/// centred on +Z, y in [-height/2, height/2]; nSegments x nRows quads; normals face the axis
/// (the concave side); u along the arc (from -X side to +X side seen from +Z), v = 0 at the top.
TriangleMesh MakeCylindricalSheet(float radius, float angleRad, float height, int nSegments, int nRows);

/// Affine transform of positions; normals by the inverse transpose, renormalised; the winding
/// is reversed when the transform mirrors (det < 0) so faces keep facing their normals.
/// Throws smoe::Error when the 3x3 part is singular.
void TransformMesh(TriangleMesh& mesh, const Mat4d& transform);

/// Reverses every triangle's winding and negates the normals (the back becomes the front).
void FlipMesh(TriangleMesh& mesh);

/// Appends src to dst (indices offset, materials kept). uv0 / uv1 are kept when either mesh has
/// them; the vertices of the other get (0, 0). Both meshes must have one normal per vertex.
void AppendMesh(TriangleMesh& dst, const TriangleMesh& src);

/// Sets every triangle's material index.
void SetMaterial(TriangleMesh& mesh, int material);

/// 4x4 affine helpers (double precision, column vectors): translation, rotation by angleRad
/// about a (non-zero, not necessarily unit) axis, per-axis scale.
Mat4d TranslationMatrix(const Vec3d& t);
Mat4d RotationMatrix(const Vec3d& axis, double angleRad);
Mat4d ScaleMatrix(const Vec3d& s);

}  // namespace smoe
