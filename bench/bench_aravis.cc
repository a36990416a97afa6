// Frames/s that the Aravis backend delivers to the app thread, and copies per
// frame, for Aravis' in-process fake camera (aravis:Fake_1) and the GigE Vision
// fake on loopback (arv-fake-gv-camera-0.8, packet size 8000), at 1280x720 and
// 1920x1080 in RGB8 and BayerRG8 (demosaiced to BGR).
//
// Usage: bench_aravis [--seconds S] [--fps F]
//   --seconds  measuring time per case (default 3)
//   --fps      frame rate asked of the camera (default 1000: the fakes' maximum,
//              so the figure is what the pipeline sustains)
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>

#include "capture/aravis_fake_gv.h"
#include "capture/aravis_source.h"

namespace viewsphere {
namespace {

struct BenchResult {
  double fps = 0;
  double copies_per_frame = 0;
  SourceStats stats;
};

StatusOr<BenchResult> Measure(const std::string& location, int width, int height, PixelFormat format,
                              double fps, double seconds) {
  StatusOr<AravisOptions> options = AravisOptions::FromLocation(location);
  if (!options.ok()) return options.status();
  AravisSource source(*options);
  VS_RETURN_IF_ERROR(source.Open());
  StreamConfig config;
  config.width = width;
  config.height = height;
  config.pixel_format = format;
  config.frame_rate = fps;
  config.buffer_count = 8;
  std::string message;
  ConfigStatus configured = source.Configure(&config, &message);
  if (configured == ConfigStatus::kInvalid) return Status(StatusCode::kInvalidArgument, message);
  if (config.width != width || config.height != height || config.pixel_format != format)
    return Status(StatusCode::kUnsupported, "camera adjusted the case: " + message);
  VS_RETURN_IF_ERROR(source.Start());

  using Clock = std::chrono::steady_clock;
  Frame frame;
  auto warmup_end = Clock::now() + std::chrono::milliseconds(300);
  while (Clock::now() < warmup_end) {
    Status status = source.Next(&frame, std::chrono::milliseconds(1000));
    if (!status.ok()) return status;
  }
  SourceStats before = source.Stats();
  auto start = Clock::now();
  auto end = start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  uint64_t frames = 0, copies = 0;
  while (Clock::now() < end) {
    Status status = source.Next(&frame, std::chrono::milliseconds(1000));
    if (!status.ok()) return status;
    ++frames;
    copies += static_cast<uint64_t>(frame.copies);
    frame = Frame();  // hand the pooled buffer back, as an app that is done with it
  }
  double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
  SourceStats after = source.Stats();
  BenchResult result;
  result.fps = frames / elapsed;
  result.copies_per_frame = frames ? static_cast<double>(copies) / frames : 0.0;
  result.stats.delivered = after.delivered - before.delivered;
  result.stats.dropped = after.dropped - before.dropped;
  result.stats.errors = after.errors - before.errors;
  return result;
}

int Run(int argc, char** argv) {
  double seconds = 3.0;
  double fps = 1000.0;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--seconds") && i + 1 < argc) seconds = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--fps") && i + 1 < argc) fps = std::atof(argv[++i]);
    else {
      std::fprintf(stderr, "usage: %s [--seconds S] [--fps F]\n", argv[0]);
      return 2;
    }
  }
  if (seconds <= 0 || fps <= 0) {
    std::fprintf(stderr, "--seconds and --fps must be positive\n");
    return 2;
  }

  std::unique_ptr<FakeGvCamera> gv_fake;
  StatusOr<std::unique_ptr<FakeGvCamera>> started = FakeGvCamera::Start(FakeGvCamera::UniqueSerial());
  if (started.ok()) gv_fake = std::move(*started);
  else std::fprintf(stderr, "GigE fake not available (%s); only the in-process fake is measured\n",
                    started.status().ToString().c_str());

  struct Case {
    const char* name;
    std::string location;
  };
  std::vector<Case> sources = {{"in-process Fake_1", "Fake_1"}};
  if (gv_fake) sources.push_back({"GigE fake 127.0.0.1", "127.0.0.1?packet_size=8000"});

  std::printf("Aravis backend, %.0f fps requested, %.1f s per case\n", fps, seconds);
  std::printf("%-22s %-10s %-9s %10s %12s %8s %7s\n", "source", "size", "format", "app fps", "copies/frame",
              "dropped", "errors");
  int failures = 0;
  for (const Case& source : sources)
    for (auto [w, h] : {std::pair{1280, 720}, std::pair{1920, 1080}})
      for (PixelFormat format : {PixelFormat::kRGB8, PixelFormat::kBayerRG8}) {
        std::string size = std::to_string(w) + "x" + std::to_string(h);
        StatusOr<BenchResult> r = Measure(source.location, w, h, format, fps, seconds);
        if (!r.ok()) {
          std::printf("%-22s %-10s %-9s failed: %s\n", source.name, size.c_str(), PixelFormatName(format),
                      r.status().ToString().c_str());
          ++failures;
          continue;
        }
        std::printf("%-22s %-10s %-9s %10.1f %12.2f %8llu %7llu\n", source.name, size.c_str(),
                    PixelFormatName(format), r->fps, r->copies_per_frame,
                    static_cast<unsigned long long>(r->stats.dropped),
                    static_cast<unsigned long long>(r->stats.errors));
        std::fflush(stdout);
      }
  return failures ? 1 : 0;
}

}  // namespace
}  // namespace viewsphere

int main(int argc, char** argv) { return viewsphere::Run(argc, argv); }
