// The PLY readers (recon/cloud/ply.h): the header check and the cloud and
// mesh readers behind it (Open3D) on arbitrary bytes. A header that claims
// more than the file holds must be refused before Open3D allocates it (the
// fuzzer's malloc limit reports an allocation above -rss_limit_mb).
#include <cstdint>
#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>
#include <open3d/utility/Logging.h>
#include <string>

#include "capture/status.h"
#include "recon/cloud/ply.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace viewsphere;
  open3d::utility::SetVerbosityLevel(open3d::utility::VerbosityLevel::Error);
  const std::string path = fuzz::ScratchDir("ply") + "/input.ply";
  fuzz::WriteBytes(path, data, size);
  const Status header = CheckPlyHeader(path);
  if (!header.ok()) VS_CHECK_MSG(header.code() == StatusCode::kCorrupt, header.message());
  StatusOr<open3d::geometry::PointCloud> cloud = ReadCloudPly(path);
  if (!cloud.ok()) VS_CHECK_MSG(cloud.status().code() == StatusCode::kCorrupt, cloud.status().message());
  if (!header.ok()) VS_CHECK(!cloud.ok());
  StatusOr<open3d::geometry::TriangleMesh> mesh = ReadMeshPly(path);
  if (!mesh.ok()) VS_CHECK_MSG(mesh.status().code() == StatusCode::kCorrupt, mesh.status().message());
  return 0;
}
