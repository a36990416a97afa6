// PLY files of the dense/cleanup/mesh steps (SESSION/dense/*.ply,
// SESSION/mesh/mesh.ply). Reading goes through Open3D (any PLY flavour);
// writing is ours because Open3D 0.16 writes x y z as double and the session
// contract is binary little-endian float x y z, float nx ny nz, uchar red
// green blue (+ int32 vertex_indices faces for meshes). Writes are atomic
// (temp file + rename), so an existing file is never replaced by a partial one.
#pragma once

#include <string>

#include "capture/status.h"

namespace open3d::geometry {
class PointCloud;
class TriangleMesh;
}  // namespace open3d::geometry

namespace viewsphere {

// Parses the text header (up to end_header) without Open3D and checks that
// the file can hold what it declares: element count x the bytes of a row
// (fixed properties, one count per list) against the bytes after the header
// (binary), one character and one separator per value (ascii). kCorrupt
// naming the file (a header claiming billions of vertices, no end_header, an
// unknown type), kNotFound when it does not exist. The readers below call it
// before handing the file to Open3D, which allocates what the header says.
Status CheckPlyHeader(const std::string& path);

// kNotFound naming the file when it does not exist, kCorrupt when its header
// fails CheckPlyHeader or Open3D cannot parse it. An empty cloud is returned
// as such (callers decide).
StatusOr<open3d::geometry::PointCloud> ReadCloudPly(const std::string& path);
Status WriteCloudPly(const std::string& path, const open3d::geometry::PointCloud& cloud);

StatusOr<open3d::geometry::TriangleMesh> ReadMeshPly(const std::string& path);
Status WriteMeshPly(const std::string& path, const open3d::geometry::TriangleMesh& mesh);

}  // namespace viewsphere
