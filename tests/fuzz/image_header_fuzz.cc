// The image-header checks on arbitrary bytes: the JPEG marker walker
// (capture/image_header.h, both walk ends, as the folder: replay and the V4L2
// MJPEG check use it) and the folder: replay's probe of every format
// (ProbeImageHeader). Neither may read outside the buffer; what they report
// must stay inside it.
#include <cstdint>
#include <vector>

#include "capture/folder_source.h"
#include "capture/image_header.h"
#include "capture/status.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace viewsphere;
  // A copy of exactly `size` bytes, so ASan sees any read past the end.
  const std::vector<uint8_t> bytes(data, data + size);
  for (JpegWalkEnd until : {JpegWalkEnd::kStartOfScan, JpegWalkEnd::kEndOfImage}) {
    const JpegWalk walk = WalkJpeg(bytes.data(), bytes.size(), until);
    VS_CHECK(walk.offset <= size);
    if (walk.header.has_sos) VS_CHECK(walk.header.scan_offset <= size);
    if (walk.header.has_eoi) VS_CHECK(walk.header.end_offset <= size && walk.header.end_offset >= 4);
    if (walk.ok() && until == JpegWalkEnd::kEndOfImage) VS_CHECK(walk.header.has_eoi);
  }
  StatusOr<ImageHeader> header = ProbeImageHeader(bytes, "fuzz.img");
  if (header.ok()) {
    VS_CHECK(header->width >= 0 && header->height >= 0);
  } else {
    VS_CHECK_MSG(header.status().code() == StatusCode::kCorrupt, header.status().message());
  }
  return 0;
}
