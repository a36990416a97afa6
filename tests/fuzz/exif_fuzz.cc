// The EXIF reader (capture/exif.h) on arbitrary bytes: it must return EXIF or
// a kCorrupt Status, never throw or crash; and what it read from a replayed
// file must be writable into a shot's JPEG, as the session store does.
//
// With VIEWSPHERE_FUZZ_EXIV2_HUNT (a fuzz build option, tests/fuzz/CMakeLists.txt) the
// harness also reads the input with Exiv2 directly and aborts on an exception
// that is not an Exiv2::AnyError, so that the fuzzer reports any input that
// makes Exiv2 throw one (the reader catches std::exception for those; one is
// known: fixtures/fuzz/exif/regressions/).
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exiv2/exiv2.hpp>
#include <opencv2/imgcodecs.hpp>
#include <typeinfo>
#include <vector>

#include "capture/exif.h"
#include "capture/status.h"

namespace {

const std::vector<uint8_t>& TinyJpeg() {
  static const std::vector<uint8_t> jpeg = [] {
    std::vector<uint8_t> out;
    VS_CHECK(cv::imencode(".jpg", cv::Mat(8, 8, CV_8UC3, cv::Scalar(40, 120, 200)), out));
    return out;
  }();
  return jpeg;
}

#ifdef VIEWSPHERE_FUZZ_EXIV2_HUNT
void Exiv2Directly(const uint8_t* data, size_t size) {
  try {
    Exiv2::Image::AutoPtr image = Exiv2::ImageFactory::open(data, static_cast<long>(size));
    image->readMetadata();
    for (const Exiv2::Exifdatum& d : image->exifData()) (void)d.toString();
  } catch (const Exiv2::AnyError&) {
  } catch (const std::exception& e) {
    std::fprintf(stderr, "exif_fuzz: Exiv2 threw a %s that is not an Exiv2::AnyError: %s\n", typeid(e).name(),
                 e.what());
    std::abort();
  }
}
#endif

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace viewsphere;
  Exiv2::LogMsg::setLevel(Exiv2::LogMsg::mute);
  const std::vector<uint8_t> bytes(data, data + size);
  StatusOr<ExifInfo> exif = ReadExifFromBuffer(bytes, "fuzz.jpg");
  if (!exif.ok()) {
    VS_CHECK_MSG(exif.status().code() == StatusCode::kCorrupt, exif.status().message());
  } else {
    (void)exif->FocalPlaneUnitMm();
    // The fields a shot takes over from its replayed file (SessionStore::ShotExif).
    ExifInfo shot;
    shot.make = exif->make;
    shot.model = exif->model;
    shot.exposure_time_s = exif->exposure_time_s;
    shot.iso = exif->iso;
    shot.datetime_original = exif->datetime_original;
    shot.subject_distance_m = exif->subject_distance_m;
    std::vector<uint8_t> jpeg = TinyJpeg();
    (void)WriteExifToBuffer(shot, &jpeg, "shot.jpg");
  }
#ifdef VIEWSPHERE_FUZZ_EXIV2_HUNT
  Exiv2Directly(data, size);
#endif
  return 0;
}
