// bench_replay: frames/s delivered to the app thread and full-frame copies per
// frame for the folder: (JPEG files) and video: (MJPG in AVI) replays at
// 1280x720 and 1920x1080, with an idle app and with an app that spends
// --work-ms per frame (decode overlaps that work in the producer thread).
// Generates its inputs in a temporary folder and removes them afterwards.
// "cpu ms/frame" is the process's CPU time per delivered frame (all threads):
// on a machine shared with other work it bounds the rate one free core gives.
//
//   bench_replay [--frames N] [--work-ms M]
#include <stdlib.h>
#include <sys/resource.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "capture/source_registry.h"

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

struct Result {
  int frames = 0;
  double seconds = 0.0;
  double cpu_seconds = 0.0;  // process CPU time, all threads: comparable on a busy machine
  double copies_per_frame = 0.0;
};

double ProcessCpuSeconds() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_utime.tv_sec + usage.ru_stime.tv_sec + 1e-6 * (usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
}

// A camera-like textured scene panning sideways: realistic JPEG sizes.
std::vector<cv::Mat> MakeFrames(cv::Size size, int count) {
  cv::RNG rng(7);
  cv::Mat coarse(size.height / 8 + 1, (size.width + 4 * count) / 8 + 1, CV_8UC3);
  rng.fill(coarse, cv::RNG::UNIFORM, 0, 255);
  cv::Mat scene;
  cv::resize(coarse, scene, cv::Size(size.width + 4 * count, size.height), 0, 0, cv::INTER_CUBIC);
  cv::Mat fine(scene.size(), CV_8UC3);
  rng.fill(fine, cv::RNG::NORMAL, 0, 3);
  scene += fine;
  std::vector<cv::Mat> frames;
  for (int k = 0; k < count; ++k) frames.push_back(scene(cv::Rect(4 * k, 0, size.width, size.height)).clone());
  return frames;
}

Result Replay(const viewsphere::SourceRegistry& registry, const std::string& uri, int work_ms) {
  Result result;
  auto source = registry.Create(uri);
  if (!source.ok()) {
    std::fprintf(stderr, "bench_replay: %s\n", source.status().ToString().c_str());
    std::exit(1);
  }
  viewsphere::Status open = (*source)->Open();
  viewsphere::StreamConfig config;
  config.buffer_count = 4;
  std::string message;
  if (!open.ok() || (*source)->Configure(&config, &message) == viewsphere::ConfigStatus::kInvalid ||
      !(*source)->Start().ok()) {
    std::fprintf(stderr, "bench_replay: cannot start %s: %s %s\n", uri.c_str(), open.ToString().c_str(),
                 message.c_str());
    std::exit(1);
  }
  long copies = 0;
  const Clock::time_point start = Clock::now();
  const double cpu_start = ProcessCpuSeconds();
  while (true) {
    viewsphere::Frame frame;
    viewsphere::Status status = (*source)->Next(&frame, std::chrono::milliseconds(10000));
    if (status.code() == viewsphere::StatusCode::kEndOfStream) break;
    if (!status.ok()) {
      std::fprintf(stderr, "bench_replay: %s: %s\n", uri.c_str(), status.ToString().c_str());
      std::exit(1);
    }
    ++result.frames;
    copies += frame.copies;
    if (work_ms > 0) std::this_thread::sleep_for(std::chrono::milliseconds(work_ms));
  }
  result.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  result.cpu_seconds = ProcessCpuSeconds() - cpu_start;
  result.copies_per_frame = result.frames ? static_cast<double>(copies) / result.frames : 0.0;
  (*source)->Close();
  return result;
}

// Decoding alone on this thread: the ceiling for the folder replay.
double DecodeOnlyFps(const std::vector<std::string>& files) {
  const Clock::time_point start = Clock::now();
  for (const std::string& file : files) {
    std::ifstream in(file, std::ios::binary);
    std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    cv::Mat image = cv::imdecode(bytes, cv::IMREAD_COLOR);
    if (image.empty()) std::exit(1);
  }
  return files.size() / std::chrono::duration<double>(Clock::now() - start).count();
}

}  // namespace

int main(int argc, char** argv) {
  int frame_count = 90;
  int work_ms = 20;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--frames") && i + 1 < argc) frame_count = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--work-ms") && i + 1 < argc) work_ms = std::atoi(argv[++i]);
    else {
      std::fprintf(stderr, "usage: bench_replay [--frames N] [--work-ms M]\n");
      return 2;
    }
  }
  if (frame_count < 2 || work_ms < 0) {
    std::fprintf(stderr, "bench_replay: --frames must be >= 2 and --work-ms >= 0\n");
    return 2;
  }
  std::string pattern = (fs::temp_directory_path() / "bench_replay_XXXXXX").string();
  if (!mkdtemp(pattern.data())) {
    std::perror("bench_replay: mkdtemp");
    return 1;
  }
  const fs::path root = pattern;
  const viewsphere::SourceRegistry registry = viewsphere::MakeBuiltinRegistry();
  std::printf("%-7s %-10s %-9s %7s %8s %9s %13s %12s\n", "source", "size", "app work", "frames", "seconds",
              "frames/s", "cpu ms/frame", "copies/frame");
  for (const cv::Size size : {cv::Size(1280, 720), cv::Size(1920, 1080)}) {
    const std::string size_name = std::to_string(size.width) + "x" + std::to_string(size.height);
    std::fprintf(stderr, "generating %d frames at %s ...\n", frame_count, size_name.c_str());
    const std::vector<cv::Mat> frames = MakeFrames(size, frame_count);
    const fs::path dir = root / size_name;
    fs::create_directories(dir);
    std::vector<std::string> files;
    for (int k = 0; k < frame_count; ++k) {
      char name[32];
      std::snprintf(name, sizeof(name), "frame_%04d.jpg", k);
      files.push_back((dir / name).string());
      cv::imwrite(files.back(), frames[k], {cv::IMWRITE_JPEG_QUALITY, 90});
    }
    const std::string video = (root / (size_name + ".avi")).string();
    cv::VideoWriter writer(video, cv::CAP_FFMPEG, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 30.0, size);
    if (!writer.isOpened()) {
      std::fprintf(stderr, "bench_replay: cannot write %s\n", video.c_str());
      return 1;
    }
    for (const cv::Mat& frame : frames) writer.write(frame);
    writer.release();
    std::fprintf(stderr, "  %s: decode alone %.1f frames/s on one thread; JPEG %.0f KiB each\n", size_name.c_str(),
                 DecodeOnlyFps(files), fs::file_size(files[0]) / 1024.0);

    for (const std::string& scheme : {std::string("folder"), std::string("video")}) {
      const std::string uri = scheme + ":" + (scheme == "folder" ? dir.string() : video);
      for (int work : {0, work_ms}) {
        const Result r = Replay(registry, uri, work);
        const std::string work_text = std::to_string(work) + " ms";
        std::printf("%-7s %-10s %-9s %7d %8.2f %9.1f %13.1f %12.2f\n", scheme.c_str(), size_name.c_str(),
                    work_text.c_str(), r.frames, r.seconds, r.frames / r.seconds, 1000.0 * r.cpu_seconds / r.frames,
                    r.copies_per_frame);
        std::fflush(stdout);
        if (work_ms == 0) break;
      }
    }
  }
  fs::remove_all(root);
  return 0;
}
