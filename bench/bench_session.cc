// Time to save one 1920x1080 shot into a session: JPEG encode + EXIF + temp
// file write + fsync + rename + directory fsync + journal append + fsync.
//
//   bench_session [--image FILE] [--dir PARENT] [--saves N] [--quality Q]
//   bench_session --open 50,500 [--image FILE] [--dir PARENT] [--keep]
//
// --open: time to read back sessions of that many shots: VerifySession and
// SessionStore::Open (what `resume`, `session info` and every post-SfM
// command start with), with each shot's JPEG structure, size and checksum
// checked (the default) and with every shot decoded as well (the previous
// behaviour, SessionVerifyOptions::decode_shots). --keep leaves the sessions
// in PARENT (their paths are printed) to time the executable on them.
//
// FILE defaults to the first image of ../shared/datasets/openmvg_sceaux_castle
// (resized to 1920x1080), else a synthetic textured frame. PARENT is where the
// temporary session is made (default /tmp; the disk matters: fsync).
// Wall-clock figures include time other processes held the CPU; the CPU
// time of the save and the fsync phases separate the two.
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "capture/exif.h"
#include "capture/session_store.h"
#include "capture/stats.h"

namespace {

using viewsphere::CameraIntrinsics;
using viewsphere::SessionHeader;
using viewsphere::SessionStore;
using viewsphere::SessionStoreOptions;
using viewsphere::ShotInput;
using Clock = std::chrono::steady_clock;

double Ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

// CPU time of this thread, ms: what a save costs a core of its own, without
// the time other processes held the CPU (this machine's 2 cores are shared).
double ThreadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

// Median and 90th percentile of `samples` (ms).
void Report(const char* what, std::vector<double> samples) {
  const double median = viewsphere::Median(samples);
  const double p90 = viewsphere::Quantile(samples, 0.9);
  std::printf("%-38s median %7.2f ms   p90 %7.2f ms   (n=%zu)\n", what, median, p90, samples.size());
}

std::string DefaultImage() {
#ifdef VIEWSPHERE_SOURCE_DIR
  const std::filesystem::path dir =
      std::filesystem::path(VIEWSPHERE_SOURCE_DIR) / ".." / "shared" / "datasets" / "openmvg_sceaux_castle" / "images";
  std::error_code ec;
  std::vector<std::string> names;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec))
    if (e.path().extension() == ".jpg" || e.path().extension() == ".JPG") names.push_back(e.path().string());
  std::sort(names.begin(), names.end());
  if (!names.empty()) return names.front();
#endif
  return "";
}

// A frame with texture at several scales, so JPEG sizes are like a photo's.
cv::Mat SyntheticFrame() {
  cv::Mat coarse(27, 48, CV_8UC3);
  cv::RNG rng(42);
  rng.fill(coarse, cv::RNG::UNIFORM, 30, 220);
  cv::Mat frame;
  cv::resize(coarse, frame, cv::Size(1920, 1080), 0, 0, cv::INTER_CUBIC);
  cv::Mat noise(frame.size(), CV_8UC3);
  rng.fill(noise, cv::RNG::NORMAL, 0, 6);
  frame += noise;
  for (int i = 0; i < 200; ++i)
    cv::circle(frame, {rng.uniform(0, 1920), rng.uniform(0, 1080)}, rng.uniform(3, 60),
               cv::Scalar(rng.uniform(0, 255), rng.uniform(0, 255), rng.uniform(0, 255)), rng.uniform(1, 4));
  return frame;
}

}  // namespace

// Median wall time of `runs` calls of `body`, ms.
template <typename F>
double MedianMs(int runs, F body) {
  std::vector<double> ms;
  for (int r = 0; r < runs; ++r) {
    const Clock::time_point t0 = Clock::now();
    body();
    ms.push_back(Ms(Clock::now() - t0));
  }
  return viewsphere::Median(ms);
}

// bench_session --open: read-back time of sessions of `counts` shots.
int BenchOpen(const cv::Mat& frame, const std::string& parent, const std::vector<int>& counts, int quality,
              bool keep) {
  std::string dir_template = parent + "/bench_session_open_XXXXXX";
  if (!::mkdtemp(dir_template.data())) {
    std::fprintf(stderr, "bench_session: cannot make a temporary folder in %s\n", parent.c_str());
    return 1;
  }
  std::printf("session read-back, %dx%d shots at JPEG quality %d, in %s (page cache warm; median of 5)\n",
              frame.cols, frame.rows, quality, dir_template.c_str());
  std::printf("%6s %9s  %-34s %-34s\n", "shots", "MiB", "VerifySession ms (check / +decode)",
              "SessionStore::Open ms (check / +decode)");
  for (int count : counts) {
    const std::string dir = dir_template + "/s" + std::to_string(count);
    SessionStoreOptions options;
    options.jpeg_quality = quality;
    options.checkpoint_every = 100;
    {
      auto store = SessionStore::Create(dir, SessionHeader(), options);
      if (!store.ok()) {
        std::fprintf(stderr, "bench_session: %s\n", store.status().ToString().c_str());
        return 1;
      }
      for (int i = 0; i < count; ++i) {
        ShotInput in;
        in.image = frame.clone();
        cv::putText(in.image, std::to_string(i), {40, 80}, cv::FONT_HERSHEY_SIMPLEX, 2.0, cv::Scalar(255, 255, 255), 3);
        if (viewsphere::Status added = (*store)->AddShot(in); !added.ok()) {
          std::fprintf(stderr, "bench_session: %s\n", added.ToString().c_str());
          return 1;
        }
      }
      if (!(*store)->Close().ok()) return 1;
    }
    uint64_t bytes = 0;
    for (const viewsphere::ShotRecord& shot : viewsphere::VerifySession(dir).shots) bytes += shot.bytes;
    viewsphere::SessionVerifyOptions check, decode;
    decode.decode_shots = true;
    bool ok = true;
    const auto verify = [&](const viewsphere::SessionVerifyOptions& v) {
      ok = ok && viewsphere::VerifySession(dir, v).status().ok();
    };
    // Closing checkpoints (a manifest write); it is not part of opening.
    const auto open_ms = [&](const viewsphere::SessionVerifyOptions& v) {
      std::vector<double> ms;
      for (int r = 0; r < 5; ++r) {
        SessionStoreOptions o;
        o.verify = v;
        const Clock::time_point t0 = Clock::now();
        auto store = SessionStore::Open(dir, o);
        ms.push_back(Ms(Clock::now() - t0));
        ok = ok && store.ok() && static_cast<int>((*store)->shots().size()) == count;
      }
      return viewsphere::Median(ms);
    };
    const double verify_check = MedianMs(5, [&] { verify(check); });
    const double verify_decode = MedianMs(5, [&] { verify(decode); });
    const double open_check = open_ms(check);
    const double open_decode = open_ms(decode);
    if (!ok) {
      std::fprintf(stderr, "bench_session: reading %s back failed\n", dir.c_str());
      return 1;
    }
    std::printf("%6d %9.1f  %9.1f / %-22.1f %9.1f / %-22.1f\n", count, static_cast<double>(bytes) / (1 << 20),
                verify_check, verify_decode, open_check, open_decode);
    if (keep) std::printf("  kept: %s\n", dir.c_str());
  }
  if (!keep) std::filesystem::remove_all(dir_template);
  return 0;
}

int main(int argc, char** argv) {
  std::string image_path = DefaultImage();
  std::string parent = "/tmp";
  int saves = 30;
  int quality = 95;
  std::vector<int> open_counts;
  bool keep = false;
  for (int i = 1; i < argc; ++i)
    if (std::string(argv[i]) == "--keep") {
      keep = true;
      for (int j = i; j + 1 < argc; ++j) argv[j] = argv[j + 1];
      --argc;
      break;
    }
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string arg = argv[i];
    if (arg == "--open") {
      std::string list = argv[i + 1];
      for (size_t pos = 0; pos < list.size();) {
        const size_t comma = std::min(list.find(',', pos), list.size());
        open_counts.push_back(std::max(1, std::atoi(list.substr(pos, comma - pos).c_str())));
        pos = comma + 1;
      }
    } else if (arg == "--image") image_path = argv[i + 1];
    else if (arg == "--dir") parent = argv[i + 1];
    else if (arg == "--saves") saves = std::max(1, std::atoi(argv[i + 1]));
    else if (arg == "--quality") quality = std::atoi(argv[i + 1]);
    else {
      std::fprintf(stderr, "usage: bench_session [--image FILE] [--dir PARENT] [--saves N] [--quality Q]\n"
                           "       bench_session --open 50,500 [--image FILE] [--dir PARENT] [--keep]\n");
      return 2;
    }
  }
  cv::Mat frame;
  if (!image_path.empty()) {
    cv::Mat loaded = cv::imread(image_path, cv::IMREAD_COLOR);
    if (loaded.empty()) {
      std::fprintf(stderr, "bench_session: cannot read %s\n", image_path.c_str());
      return 1;
    }
    cv::resize(loaded, frame, cv::Size(1920, 1080), 0, 0, cv::INTER_AREA);
  } else {
    frame = SyntheticFrame();
  }
  if (!open_counts.empty()) return BenchOpen(frame, parent, open_counts, quality, keep);

  std::string dir_template = parent + "/bench_session_XXXXXX";
  if (!::mkdtemp(dir_template.data())) {
    std::fprintf(stderr, "bench_session: cannot make a temporary folder in %s\n", parent.c_str());
    return 1;
  }
  const std::string dir = dir_template + "/session";
  SessionHeader header;
  header.camera.uri = "bench:1080p";
  header.camera.backend = "bench";
  CameraIntrinsics k;
  k.model = "PINHOLE";
  k.width = 1920;
  k.height = 1080;
  k.params = {1500.0, 1500.0, 960.0, 540.0};
  k.source = "user";
  header.intrinsics = k;
  SessionStoreOptions options;
  options.jpeg_quality = quality;
  options.checkpoint_every = 1000000;  // manifest rewrites timed separately
  // The fault hook, called before each write step, doubles as a stopwatch.
  std::vector<std::pair<viewsphere::SessionWriteStep, Clock::time_point>> marks;
  options.fault_hook = [&marks](viewsphere::SessionWriteStep step, const std::string&) {
    marks.emplace_back(step, Clock::now());
    return 0;
  };
  auto store = SessionStore::Create(dir, header, options);
  if (!store.ok()) {
    std::fprintf(stderr, "bench_session: %s\n", store.status().ToString().c_str());
    return 1;
  }

  std::printf("image: %s, 1920x1080, JPEG quality %d, session in %s\n",
              image_path.empty() ? "synthetic" : image_path.c_str(), quality, parent.c_str());
  std::vector<double> save_ms, save_cpu_ms, encode_ms, exif_ms;
  constexpr int kBeforeFirstStep = viewsphere::kNumSessionWriteSteps;  // encode + EXIF + checksum inside AddShot
  std::vector<std::vector<double>> step_ms(viewsphere::kNumSessionWriteSteps + 1);
  size_t bytes = 0;
  for (int i = 0; i < saves + 2; ++i) {  // 2 warm-up saves
    cv::Mat shot = frame.clone();
    cv::putText(shot, std::to_string(i), {40, 80}, cv::FONT_HERSHEY_SIMPLEX, 2.0, cv::Scalar(255, 255, 255), 3);
    // Encode and EXIF alone, for the breakdown.
    Clock::time_point t0 = Clock::now();
    std::vector<uint8_t> encoded;
    cv::imencode(".jpg", shot, encoded, {cv::IMWRITE_JPEG_QUALITY, quality});
    Clock::time_point t1 = Clock::now();
    viewsphere::ExifInfo exif = viewsphere::ExifForIntrinsics(k, 2.0);
    exif.datetime_original = "2024:01:01 00:00:00";
    if (!viewsphere::WriteExifToBuffer(exif, &encoded, "bench").ok()) return 1;
    Clock::time_point t2 = Clock::now();
    // The whole save as the recorder does it.
    ShotInput in;
    in.image = shot;
    viewsphere::ShotRecord saved;
    marks.clear();
    const double cpu0 = ThreadCpuMs();
    viewsphere::Status status = (*store)->AddShot(in, &saved);
    Clock::time_point t3 = Clock::now();
    const double cpu1 = ThreadCpuMs();
    if (!status.ok()) {
      std::fprintf(stderr, "bench_session: %s\n", status.ToString().c_str());
      return 1;
    }
    if (i < 2) continue;
    encode_ms.push_back(Ms(t1 - t0));
    exif_ms.push_back(Ms(t2 - t1));
    save_ms.push_back(Ms(t3 - t2));
    save_cpu_ms.push_back(cpu1 - cpu0);
    bytes += saved.bytes;
    // Phase k lasts from the hook call of step k to the next call (or the end).
    if (!marks.empty()) step_ms[kBeforeFirstStep].push_back(Ms(marks.front().second - t2));
    for (size_t m = 0; m < marks.size(); ++m)
      step_ms[static_cast<int>(marks[m].first)].push_back(
          Ms((m + 1 < marks.size() ? marks[m + 1].second : t3) - marks[m].second));
  }
  std::vector<double> checkpoint_ms;
  for (int i = 0; i < 5; ++i) {
    Clock::time_point t0 = Clock::now();
    if (!(*store)->Checkpoint().ok()) return 1;
    checkpoint_ms.push_back(Ms(Clock::now() - t0));
  }
  std::printf("mean JPEG size %.0f kB\n", static_cast<double>(bytes) / static_cast<double>(saves) / 1024.0);
  Report("  JPEG encode (cv::imencode)", encode_ms);
  Report("  EXIF (WriteExifToBuffer)", exif_ms);
  Report("save one shot (AddShot, all of it)", save_ms);
  Report("  CPU time of that save", save_cpu_ms);
  Report("  in AddShot: encode + EXIF + checksum", step_ms[kBeforeFirstStep]);
  for (int k = 0; k < viewsphere::kNumSessionWriteSteps; ++k)
    if (!step_ms[k].empty())
      Report(("  in AddShot: " + std::string(viewsphere::SessionWriteStepName(
                                     static_cast<viewsphere::SessionWriteStep>(k))))
                 .c_str(),
             step_ms[k]);
  Report(("manifest rewrite (" + std::to_string(saves + 2) + " shots)").c_str(), checkpoint_ms);
  (void)(*store)->Close();
  std::filesystem::remove_all(dir_template);
  return 0;
}
