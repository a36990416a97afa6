// The COLMAP model readers (recon/sfm/colmap_model.h, ReadSparseModel), text
// and binary. The input is one byte that picks the format (even: binary,
// odd: text) and then cameras, images and points3D, separated by "\n@@@\n"
// (fixtures/fuzz/colmap_model/ is written that way by make_seeds). A model
// read must be the model or a Status; never a crash, an exception, or an
// allocation that the file's size does not justify.
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

#include "capture/status.h"
#include "recon/sfm/colmap_model.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace viewsphere;
  if (size == 0) return 0;
  const bool binary = data[0] % 2 == 0;
  const std::string dir = fuzz::ScratchDir("colmap_model") + "/model";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  std::string_view rest(reinterpret_cast<const char*>(data) + 1, size - 1);
  constexpr std::string_view kSeparator = "\n@@@\n";
  for (const char* name : {"cameras", "images", "points3D"}) {
    const size_t end = rest.find(kSeparator);
    const std::string_view part = rest.substr(0, end);
    fuzz::WriteBytes(dir + "/" + name + (binary ? ".bin" : ".txt"), std::string(part));
    rest = end == std::string_view::npos ? std::string_view() : rest.substr(end + kSeparator.size());
  }
  StatusOr<SparseModel> model = ReadSparseModel(dir);
  if (!model.ok()) {
    VS_CHECK_MSG(model.status().code() == StatusCode::kCorrupt, model.status().message());
    return 0;
  }
  (void)model->Validate();
  return 0;
}
