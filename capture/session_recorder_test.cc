#include "capture/session_recorder.h"

#include <unistd.h>

#include <deque>
#include <functional>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "capture/session_store.h"
#include "tests/e2e_util.h"

namespace viewsphere {
namespace {

namespace fs = std::filesystem;

using viewsphere_test::TempDir;

// One scripted result of Next(): a frame, or an error.
struct Step {
  Status status;
  cv::Mat image;
  std::string name;
  std::optional<ExifInfo> exif;
};

// One textured scene; frame `shift` is it moved by `shift` pixels, so
// consecutive frames differ the way a slowly moving camera's do.
cv::Mat Sharp(int shift) {
  static const cv::Mat scene = [] {
    cv::Mat image(300, 400, CV_8UC3);
    cv::RNG rng(7);
    rng.fill(image, cv::RNG::UNIFORM, 40, 215);
    cv::GaussianBlur(image, image, cv::Size(3, 3), 0.8);
    return image;
  }();
  return scene(cv::Rect(shift % 40, 20, 320, 240)).clone();
}

cv::Mat Blurred(int shift) {
  cv::Mat image = Sharp(shift);
  cv::GaussianBlur(image, image, cv::Size(0, 0), 4.0);
  return image;
}

Step FrameStep(const cv::Mat& image, const std::string& name = "") { return Step{Status::Ok(), image, name, {}}; }
Step ErrorStep(StatusCode code, const std::string& message) { return Step{Status(code, message), {}, "", {}}; }

// A source that plays a script; a replay ends with kEndOfStream.
class ScriptedSource final : public FrameSource {
 public:
  ScriptedSource(std::deque<Step> script, SourceInfo info, bool adjust)
      : script_(std::move(script)), info_(std::move(info)), adjust_(adjust) {}
  SourceInfo Info() const override { return info_; }
  StatusOr<ControlValue> GetControl(ControlId id) const override {
    if (id == ControlId::kExposureUs) return ControlValue(exposure_us_);
    if (id == ControlId::kAutoExposure) return ControlValue(auto_exposure_);
    return FrameSource::GetControl(id);
  }

 protected:
  Status DoOpen() override { return Status::Ok(); }
  ConfigStatus DoConfigure(StreamConfig* config, std::string* message) override {
    if (adjust_ && config->width != 320) {
      *message = "width " + std::to_string(config->width) + " -> 320";
      config->width = 320;
      config->height = 240;
      return ConfigStatus::kAdjusted;
    }
    return ConfigStatus::kValid;
  }
  Status DoStart() override { return Status::Ok(); }
  Status DoNext(Frame* frame, std::chrono::milliseconds) override {
    if (script_.empty()) return Status(StatusCode::kEndOfStream, "end of script");
    Step step = std::move(script_.front());
    script_.pop_front();
    if (!step.status.ok()) return step.status;
    frame->image = step.image;
    frame->sequence = sequence_++;
    frame->timestamp_ns = static_cast<int64_t>(frame->sequence) * 100'000'000;  // 10 fps
    frame->source_name = step.name;
    frame->exif = step.exif;
    return Status::Ok();
  }
  Status DoStop() override { return Status::Ok(); }
  void DoClose() override {}
  Status DoSetControl(ControlId id, const ControlValue& value) override {
    if (id == ControlId::kExposureUs) exposure_us_ = std::get<double>(value);
    else if (id == ControlId::kAutoExposure) auto_exposure_ = std::get<bool>(value);
    else return FrameSource::DoSetControl(id, value);
    return Status::Ok();
  }

 private:
  std::deque<Step> script_;
  SourceInfo info_;
  bool adjust_;
  uint64_t sequence_ = 0;
  double exposure_us_ = 8000.0;
  bool auto_exposure_ = true;
};

// A registry with "replay:" and "folder:" (kCapReplay) and "live:" (kCapLive) scripted backends.
SourceRegistry ScriptedRegistry(std::deque<Step> script, double pixel_pitch_um = 0.0, bool adjust = false) {
  SourceRegistry registry;
  for (const char* scheme : {"replay", "folder", "live"}) {
    Backend b;
    b.scheme = scheme;
    b.description = "scripted test source";
    b.capabilities = std::string(scheme) == "live" ? (kCapLive | kCapControls) : kCapReplay;
    b.create = [script, scheme, pixel_pitch_um, adjust](const std::string& location)
        -> StatusOr<std::unique_ptr<FrameSource>> {
      SourceInfo info;
      info.uri = std::string(scheme) + ":" + location;
      info.backend = scheme;
      info.model = "Scripted";
      info.pixel_pitch_um = pixel_pitch_um;
      return std::unique_ptr<FrameSource>(new ScriptedSource(script, info, adjust));
    };
    registry.Register(b);
  }
  return registry;
}

struct Captured {
  std::vector<std::string> info;
  std::vector<std::string> warnings;
  RecordEvents Events() {
    RecordEvents e;
    e.info = [this](const std::string& line) { info.push_back(line); };
    e.warning = [this](const std::string& line) { warnings.push_back(line); };
    return e;
  }
  bool InfoHas(const std::string& text) const {
    for (const std::string& line : info)
      if (line.find(text) != std::string::npos) return true;
    return false;
  }
  bool WarningHas(const std::string& text) const {
    for (const std::string& line : warnings)
      if (line.find(text) != std::string::npos) return true;
    return false;
  }
};

RecordOptions Options(const std::string& uri, const std::string& dir) {
  RecordOptions o;
  o.camera_uri = uri;
  o.session_dir = dir;
  return o;
}

TEST(SessionRecorderTest, ALoopingReplayOfABadFileKeepsACappedListAndCountsEveryOne) {
  TempDir tmp;
  // A looping replay meets its one unreadable file on every round.
  constexpr int kRounds = 3 * kMaxBadInputMessages + 7;
  std::deque<Step> script = {FrameStep(Sharp(1), "a.jpg")};
  for (int i = 0; i < kRounds; ++i)
    script.push_back(ErrorStep(StatusCode::kCorrupt, "bad.jpg is truncated; remove or replace it"));
  script.push_back(FrameStep(Sharp(2), "b.jpg"));
  SourceRegistry registry = ScriptedRegistry(script);
  Captured out;
  RecordSummary summary = RecordShots(Options("replay:x", tmp.Sub("s")), registry, out.Events());
  EXPECT_EQ(summary.shots_saved, 2);
  EXPECT_EQ(summary.bad_input_count, kRounds);
  EXPECT_EQ(summary.bad_inputs.size(), static_cast<size_t>(kMaxBadInputMessages));
  int warned = 0;
  for (const std::string& line : out.warnings) warned += line.find("bad.jpg") != std::string::npos;
  EXPECT_EQ(warned, kMaxBadInputMessages);
  EXPECT_TRUE(out.WarningHas("further ones are counted, not listed"));
  EXPECT_EQ(summary.status.code(), StatusCode::kCorrupt);
  EXPECT_NE(summary.status.message().find(std::to_string(kRounds) + " input files"), std::string::npos)
      << summary.status.ToString();
}

TEST(SessionRecorderTest, ReplaySkipsBadFilesSavesTheRestAndFails) {
  TempDir tmp;
  std::deque<Step> script = {FrameStep(Sharp(1), "a.jpg"),
                             ErrorStep(StatusCode::kCorrupt, "empty.jpg is empty (0 bytes); remove or replace it"),
                             FrameStep(Sharp(2), "b.jpg"),
                             ErrorStep(StatusCode::kCorrupt, "cut.jpg is truncated; remove or replace it"),
                             FrameStep(Sharp(3), "c.jpg")};
  SourceRegistry registry = ScriptedRegistry(script);
  Captured out;
  RecordSummary summary = RecordShots(Options("replay:x", tmp.Sub("s")), registry, out.Events());
  EXPECT_EQ(summary.status.code(), StatusCode::kCorrupt) << summary.status.ToString();
  EXPECT_EQ(summary.shots_saved, 3);
  EXPECT_EQ(summary.session_shots, 3);
  ASSERT_EQ(summary.bad_inputs.size(), 2u);
  EXPECT_TRUE(out.WarningHas("empty.jpg"));
  EXPECT_TRUE(out.WarningHas("cut.jpg"));
  EXPECT_TRUE(out.InfoHas("shot 3 saved shots/0003.jpg from c.jpg"));
  EXPECT_TRUE(out.InfoHas("no intrinsics: COLMAP will guess the focal length"));

  SessionSnapshot snap = VerifySession(tmp.Sub("s"));
  ASSERT_TRUE(snap.status().ok()) << snap.status().ToString();
  ASSERT_EQ(snap.shots.size(), 3u);
  EXPECT_EQ(snap.shots[0].source_name, "a.jpg");
  EXPECT_EQ(snap.shots[2].source_name, "c.jpg");
  EXPECT_EQ(snap.header.camera.uri, "replay:x");
  EXPECT_FALSE(snap.header.intrinsics.has_value());
  EXPECT_EQ(snap.header.options["camera"], "replay:x");
}

TEST(SessionRecorderTest, CountStopsAndResumeContinuesNumbering) {
  TempDir tmp;
  std::deque<Step> script;
  for (int i = 0; i < 10; ++i) script.push_back(FrameStep(Sharp(i), "f" + std::to_string(i) + ".jpg"));
  SourceRegistry registry = ScriptedRegistry(script);
  RecordOptions options = Options("replay:x", tmp.Sub("s"));
  options.count = 3;
  options.camera_params = "PINHOLE 300,300,160,120";
  Captured first;
  RecordSummary a = RecordShots(options, registry, first.Events());
  ASSERT_TRUE(a.status.ok()) << a.status.ToString();
  EXPECT_EQ(a.shots_saved, 3);
  EXPECT_FALSE(a.resumed);
  EXPECT_TRUE(first.InfoHas("shot 3/3 saved shots/0003.jpg"));
  const std::vector<ShotRecord> before = VerifySession(tmp.Sub("s")).shots;

  options.count = 2;
  options.camera_params.clear();
  Captured second;
  RecordSummary b = RecordShots(options, registry, second.Events());
  ASSERT_TRUE(b.status.ok()) << b.status.ToString();
  EXPECT_TRUE(b.resumed);
  EXPECT_EQ(b.shots_saved, 2);
  EXPECT_EQ(b.session_shots, 5);
  EXPECT_TRUE(second.InfoHas("continuing session"));
  EXPECT_TRUE(second.InfoHas("shot 5/5 saved shots/0005.jpg"));
  SessionSnapshot snap = VerifySession(tmp.Sub("s"));
  ASSERT_TRUE(snap.status().ok());
  ASSERT_EQ(snap.shots.size(), 5u);
  for (size_t i = 0; i < before.size(); ++i) EXPECT_EQ(snap.shots[i].checksum, before[i].checksum);
  // The session keeps the intrinsics of its first run.
  ASSERT_TRUE(snap.header.intrinsics.has_value());
  EXPECT_EQ(snap.header.intrinsics->source, "user");
  EXPECT_DOUBLE_EQ(snap.header.intrinsics->fx(), 300.0);

  // Another camera on resume: a warning, not a failure.
  options.camera_uri = "live:other";
  options.count = 1;
  options.interval_s = 0;
  Captured third;
  RecordSummary c = RecordShots(options, registry, third.Events());
  EXPECT_TRUE(c.status.ok()) << c.status.ToString();
  EXPECT_TRUE(third.WarningHas("was recorded with camera replay:x"));
}

TEST(SessionRecorderTest, BlurredFramesAreRejectedWithTheirReason) {
  TempDir tmp;
  std::deque<Step> script;
  for (int i = 0; i < 5; ++i) script.push_back(FrameStep(Sharp(i), "s" + std::to_string(i) + ".jpg"));
  script.push_back(FrameStep(Blurred(5), "blurry.jpg"));
  script.push_back(FrameStep(Sharp(6), "s6.jpg"));
  SourceRegistry registry = ScriptedRegistry(script);
  Captured out;
  RecordSummary summary = RecordShots(Options("replay:x", tmp.Sub("s")), registry, out.Events());
  ASSERT_TRUE(summary.status.ok()) << summary.status.ToString();
  EXPECT_EQ(summary.shots_saved, 6);
  EXPECT_EQ(summary.frames_rejected, 1);
  EXPECT_EQ(summary.rejected_by_verdict["blurred"], 1);
  EXPECT_TRUE(out.InfoHas("frame blurry.jpg rejected:"));
  for (const ShotRecord& shot : VerifySession(tmp.Sub("s")).shots) EXPECT_NE(shot.source_name, "blurry.jpg");
}

TEST(SessionRecorderTest, MotionTestIsOffForFolderReplaysUnlessAsked) {
  TempDir tmp;
  // Separate photos 30 px apart (60 px at the gate's analysis width).
  std::deque<Step> script;
  for (int i = 0; i < 4; ++i) script.push_back(FrameStep(Sharp(i % 2 == 0 ? 0 : 30), "p" + std::to_string(i) + ".jpg"));
  SourceRegistry registry = ScriptedRegistry(script);

  RecordSummary video_like = RecordShots(Options("replay:x", tmp.Sub("replay")), registry, {});
  ASSERT_TRUE(video_like.status.ok()) << video_like.status.ToString();
  EXPECT_EQ(video_like.rejected_by_verdict["motion"], 3);
  EXPECT_EQ(video_like.shots_saved, 1);

  RecordSummary photos = RecordShots(Options("folder:x", tmp.Sub("folder")), registry, {});
  ASSERT_TRUE(photos.status.ok()) << photos.status.ToString();
  EXPECT_EQ(photos.shots_saved, 4);
  std::vector<ShotRecord> shots = VerifySession(tmp.Sub("folder")).shots;
  ASSERT_EQ(shots.size(), 4u);
  EXPECT_GT(shots[1].quality.motion_px, 12.0);  // measured and recorded all the same

  RecordOptions strict = Options("folder:x", tmp.Sub("strict"));
  strict.check_motion = true;
  EXPECT_EQ(RecordShots(strict, registry, {}).rejected_by_verdict["motion"], 3);
}

TEST(SessionRecorderTest, LocksControlsAndRecordsThem) {
  TempDir tmp;
  std::deque<Step> script = {FrameStep(Sharp(1)), FrameStep(Sharp(1))};
  SourceRegistry registry = ScriptedRegistry(script);
  RecordOptions options = Options("live:cam", tmp.Sub("locked"));
  options.count = 1;
  Captured out;
  RecordSummary summary = RecordShots(options, registry, out.Events());
  ASSERT_TRUE(summary.status.ok()) << summary.status.ToString();
  EXPECT_TRUE(out.InfoHas("locked"));
  SessionSnapshot snap = VerifySession(tmp.Sub("locked"));
  ASSERT_EQ(snap.header.locked_controls.count("exposure_us"), 1u);
  EXPECT_DOUBLE_EQ(std::get<double>(snap.header.locked_controls["exposure_us"]), 8000.0);
  ASSERT_EQ(snap.header.locked_controls.count("auto_exposure"), 1u);
  EXPECT_FALSE(std::get<bool>(snap.header.locked_controls["auto_exposure"]));

  options.session_dir = tmp.Sub("unlocked");
  options.lock_controls = false;
  summary = RecordShots(options, registry, out.Events());
  ASSERT_TRUE(summary.status.ok());
  EXPECT_TRUE(VerifySession(tmp.Sub("unlocked")).header.locked_controls.empty());
}

TEST(SessionRecorderTest, StopRequestEndsCleanly) {
  TempDir tmp;
  std::deque<Step> script;
  for (int i = 0; i < 20; ++i) script.push_back(FrameStep(Sharp(0)));
  SourceRegistry registry = ScriptedRegistry(script);
  Captured out;
  RecordEvents events = out.Events();
  int polls = 0;
  events.stop_requested = [&polls, &out] { return ++polls > 1 && out.InfoHas("shot 4 saved"); };
  RecordSummary summary = RecordShots(Options("replay:x", tmp.Sub("s")), registry, events);
  EXPECT_TRUE(summary.status.ok()) << summary.status.ToString();
  EXPECT_TRUE(summary.interrupted);
  EXPECT_EQ(summary.shots_saved, 4);
  SessionSnapshot snap = VerifySession(tmp.Sub("s"));
  EXPECT_TRUE(snap.status().ok());
  EXPECT_EQ(snap.shots.size(), 4u);
  EXPECT_EQ(snap.manifest_seq, snap.journal_seq);  // checkpointed on the way out
}

// A poll_key that gives `keys` one per call, then kNone.
std::function<RecordKey()> KeysInOrder(std::deque<RecordKey>* keys) {
  return [keys] {
    if (keys->empty()) return RecordKey::kNone;
    const RecordKey k = keys->front();
    keys->pop_front();
    return k;
  };
}

TEST(SessionRecorderTest, KeysShootOnlyWhenPressed) {
  TempDir tmp;
  std::deque<Step> script;
  for (int i = 0; i < 12; ++i) script.push_back(FrameStep(Sharp(0)));
  SourceRegistry registry = ScriptedRegistry(script);
  RecordOptions options = Options("live:cam", tmp.Sub("s"));
  options.keys = true;
  std::deque<RecordKey> keys = {RecordKey::kNone, RecordKey::kShoot, RecordKey::kNone, RecordKey::kNone,
                                RecordKey::kShoot, RecordKey::kNone, RecordKey::kQuit};
  Captured out;
  RecordEvents events = out.Events();
  events.poll_key = KeysInOrder(&keys);
  RecordSummary summary = RecordShots(options, registry, events);
  EXPECT_TRUE(summary.status.ok()) << summary.status.ToString();
  EXPECT_TRUE(summary.interrupted);
  EXPECT_EQ(summary.shots_saved, 2);
  EXPECT_GE(summary.frames_seen, 3);  // the keys are read before and after each frame
}

// A key pressed while the recorder waited for a frame shoots that frame, not
// the one after it (key to shot: one camera frame less).
TEST(SessionRecorderTest, AKeyPressedWhileAFrameIsAwaitedShootsThatFrame) {
  TempDir tmp;
  std::deque<Step> script;
  for (int i = 0; i < 4; ++i) script.push_back(FrameStep(Sharp(0)));
  SourceRegistry registry = ScriptedRegistry(script);
  RecordOptions options = Options("live:cam", tmp.Sub("s"));
  options.keys = true;
  // Before frame 1: nothing; while it was awaited: shoot; then quit.
  std::deque<RecordKey> keys = {RecordKey::kNone, RecordKey::kShoot, RecordKey::kQuit};
  Captured out;
  RecordEvents events = out.Events();
  events.poll_key = KeysInOrder(&keys);
  RecordSummary summary = RecordShots(options, registry, events);
  EXPECT_TRUE(summary.status.ok()) << summary.status.ToString();
  EXPECT_EQ(summary.shots_saved, 1);
  EXPECT_EQ(summary.frames_seen, 1);
}

TEST(SessionRecorderTest, ReplayIntervalCountsFrameTimestamps) {
  TempDir tmp;
  std::deque<Step> script;
  for (int i = 0; i < 10; ++i) script.push_back(FrameStep(Sharp(0)));  // 10 fps
  SourceRegistry registry = ScriptedRegistry(script);
  RecordOptions options = Options("replay:x", tmp.Sub("s"));
  options.interval_s = 0.3;
  RecordSummary summary = RecordShots(options, registry, {});
  ASSERT_TRUE(summary.status.ok());
  EXPECT_EQ(summary.shots_saved, 4);  // frames 0, 3, 6, 9
  std::vector<ShotRecord> shots = VerifySession(tmp.Sub("s")).shots;
  ASSERT_EQ(shots.size(), 4u);
  EXPECT_EQ(shots[1].timestamp_ns, 300'000'000);
}

TEST(SessionRecorderTest, DeviceLostKeepsSavedShots) {
  TempDir tmp;
  std::deque<Step> script = {FrameStep(Sharp(0)), FrameStep(Sharp(0)),
                             ErrorStep(StatusCode::kDeviceLost, "camera cam was unplugged; reconnect it")};
  SourceRegistry registry = ScriptedRegistry(script);
  RecordOptions options = Options("live:cam", tmp.Sub("s"));
  options.interval_s = 0;
  RecordSummary summary = RecordShots(options, registry, {});
  EXPECT_EQ(summary.status.code(), StatusCode::kDeviceLost);
  EXPECT_NE(summary.status.message().find("unplugged"), std::string::npos);
  EXPECT_EQ(summary.shots_saved, 2);
  EXPECT_EQ(VerifySession(tmp.Sub("s")).shots.size(), 2u);
}

TEST(SessionRecorderTest, AdjustedConfigurationIsReported) {
  TempDir tmp;
  SourceRegistry registry = ScriptedRegistry({FrameStep(Sharp(0))}, 0.0, /*adjust=*/true);
  RecordOptions options = Options("replay:x", tmp.Sub("s"));
  options.width = 333;
  Captured out;
  RecordSummary summary = RecordShots(options, registry, out.Events());
  EXPECT_TRUE(summary.status.ok()) << summary.status.ToString();
  EXPECT_TRUE(out.WarningHas("camera adjusted the request: width 333 -> 320"));
}

TEST(SessionRecorderTest, BadInputsFailBeforeAnythingIsWritten) {
  TempDir tmp;
  SourceRegistry registry = ScriptedRegistry({FrameStep(Sharp(0))});
  RecordOptions options = Options("replay:x", tmp.Sub("s"));
  options.camera_params = "PINHOLE 300,300";
  EXPECT_EQ(RecordShots(options, registry, {}).status.code(), StatusCode::kInvalidArgument);
  options.camera_params.clear();
  options.calibration_file = tmp.Sub("missing.json");
  EXPECT_FALSE(RecordShots(options, registry, {}).status.ok());
  options.calibration_file.clear();
  options.camera_uri = "nosuch:thing";
  EXPECT_EQ(RecordShots(options, registry, {}).status.code(), StatusCode::kInvalidArgument);
  EXPECT_FALSE(fs::exists(tmp.Sub("s/session.json")));
  options.camera_uri = "replay:x";
  options.jpeg_quality = 0;
  EXPECT_EQ(RecordShots(options, registry, {}).status.code(), StatusCode::kInvalidArgument);
}

TEST(SessionRecorderTest, IntrinsicsPrecedence) {
  SourceInfo info;
  info.uri = "aravis:cam";
  ExifInfo exif;
  exif.make = "Canon";
  exif.model = "EOS";
  exif.focal_length_mm = 10.0;
  exif.focal_plane_x_resolution = 1000.0;  // pixels per cm
  exif.focal_plane_y_resolution = 1000.0;
  exif.focal_plane_resolution_unit = 3;
  exif.pixel_x_dimension = 320;
  exif.pixel_y_dimension = 240;
  std::string note;
  RecordOptions options;

  // Nothing known.
  auto none = ResolveIntrinsics(options, info, std::nullopt, 320, 240, &note);
  ASSERT_TRUE(none.ok());
  EXPECT_FALSE(none->has_value());
  EXPECT_NE(note.find("no intrinsics: COLMAP will guess the focal length; give --camera-params or calibrate"),
            std::string::npos);

  // EXIF of the replayed file.
  auto from_exif = ResolveIntrinsics(options, info, exif, 320, 240, &note);
  ASSERT_TRUE(from_exif.ok() && from_exif->has_value());
  EXPECT_EQ((*from_exif)->source.rfind("exif", 0), 0u);

  // Pixel pitch without a lens focal length is skipped (with a hint), with one it wins over EXIF.
  info.pixel_pitch_um = 5.0;
  auto pitch_only = ResolveIntrinsics(options, info, std::nullopt, 320, 240, &note);
  ASSERT_TRUE(pitch_only.ok());
  EXPECT_FALSE(pitch_only->has_value());
  EXPECT_NE(note.find("--lens-focal-mm"), std::string::npos);
  options.lens_focal_length_mm = 8.0;
  auto pitch = ResolveIntrinsics(options, info, exif, 320, 240, &note);
  ASSERT_TRUE(pitch.ok() && pitch->has_value());
  EXPECT_NEAR((*pitch)->fx(), 8.0 / 5.0e-3, 1e-6);  // 1600 px

  // --camera-params beats everything.
  options.camera_params = "PINHOLE 500,501,160,120";
  auto user = ResolveIntrinsics(options, info, exif, 320, 240, &note);
  ASSERT_TRUE(user.ok() && user->has_value());
  EXPECT_EQ((*user)->source, "user");
  EXPECT_DOUBLE_EQ((*user)->fy(), 501.0);

  // A calibration file beats the pixel pitch and is scaled to the stream size.
  TempDir tmp;
  Calibration calibration;
  calibration.intrinsics.model = "PINHOLE";
  calibration.intrinsics.width = 640;
  calibration.intrinsics.height = 480;
  calibration.intrinsics.params = {600.0, 600.0, 320.0, 240.0};
  calibration.intrinsics.source = "calibration";
  ASSERT_TRUE(SaveCalibration(tmp.Sub("cal.json"), calibration).ok());
  options.camera_params.clear();
  options.calibration_file = tmp.Sub("cal.json");
  auto calibrated = ResolveIntrinsics(options, info, exif, 320, 240, &note);
  ASSERT_TRUE(calibrated.ok() && calibrated->has_value()) << calibrated.status().ToString();
  EXPECT_EQ((*calibrated)->source, "calibration");
  EXPECT_NEAR((*calibrated)->fx(), 300.0, 1e-6);
  EXPECT_EQ((*calibrated)->width, 320);
  // ...but not to another aspect ratio.
  auto wrong = ResolveIntrinsics(options, info, exif, 320, 320, &note);
  EXPECT_EQ(wrong.status().code(), StatusCode::kInvalidArgument);
}

TEST(SessionRecorderTest, OptionsCheck) {
  RecordOptions o = Options("folder:/x", "/tmp/s");
  EXPECT_TRUE(o.Check().ok());
  RecordOptions bad = o;
  bad.camera_uri.clear();
  EXPECT_FALSE(bad.Check().ok());
  bad = o;
  bad.count = -1;
  EXPECT_FALSE(bad.Check().ok());
  bad = o;
  bad.pixel_format = "Nonsense";
  EXPECT_NE(bad.Check().message().find("Nonsense"), std::string::npos);
  bad = o;
  bad.camera_params = "PINHOLE 1,1,1,1";
  bad.calibration_file = "c.json";
  EXPECT_FALSE(bad.Check().ok());
}

// Writes real image files `names` (textured, a few pixels apart) into a new folder.
std::string WriteImageFolder(const std::string& folder, const std::vector<std::string>& names) {
  fs::create_directories(folder);
  int shift = 0;
  for (const std::string& name : names) {
    EXPECT_TRUE(cv::imwrite(folder + "/" + name, Sharp(shift)));
    shift += 3;
  }
  return folder;
}

SourceRegistry FolderRegistry() {
  SourceRegistry registry;
  registry.Register(MakeFolderBackend());
  return registry;
}

TEST(SessionRecorderTest, ReplayedFileWhoseNameIsNotUtf8IsSkippedClearly) {
  TempDir tmp;
  const std::string folder = WriteImageFolder(tmp.Sub("photos"), {"a.jpg", "img\xff.jpg", "c.jpg"});
  ASSERT_TRUE(fs::exists(folder + "/img\xff.jpg"));
  Captured out;
  RecordSummary summary = RecordShots(Options("folder:" + folder, tmp.Sub("s")), FolderRegistry(), out.Events());
  EXPECT_EQ(summary.shots_saved, 2);
  EXPECT_EQ(summary.status.code(), StatusCode::kCorrupt) << summary.status.ToString();
  ASSERT_EQ(summary.bad_inputs.size(), 1u);
  const std::string& message = summary.bad_inputs[0];
  EXPECT_NE(message.find("img\\xff.jpg"), std::string::npos) << message;
  EXPECT_NE(message.find("not valid UTF-8"), std::string::npos) << message;
  EXPECT_NE(message.find("rename"), std::string::npos) << message;
  EXPECT_TRUE(out.WarningHas("img\\xff.jpg"));
  SessionSnapshot snap = VerifySession(tmp.Sub("s"));
  EXPECT_TRUE(snap.status().ok()) << snap.status().ToString();
  EXPECT_TRUE(snap.problems.empty());
  ASSERT_EQ(snap.shots.size(), 2u);
  EXPECT_EQ(snap.shots[0].source_name, "a.jpg");
  EXPECT_EQ(snap.shots[1].source_name, "c.jpg");

  // A session folder whose name is not UTF-8 records as any other.
  RecordSummary odd_session =
      RecordShots(Options("folder:" + folder, tmp.Sub("s\xff")), FolderRegistry(), Captured().Events());
  EXPECT_EQ(odd_session.shots_saved, 2);
  EXPECT_TRUE(VerifySession(tmp.Sub("s\xff")).status().ok());

  // A replayed folder whose own name is not UTF-8 is named in the session's
  // header: refused before anything is written.
  const std::string odd_folder = WriteImageFolder(tmp.Sub("ph\xf6tos"), {"a.jpg", "b.jpg"});
  RecordSummary refused =
      RecordShots(Options("folder:" + odd_folder, tmp.Sub("t")), FolderRegistry(), Captured().Events());
  EXPECT_EQ(refused.status.code(), StatusCode::kInvalidArgument) << refused.status.ToString();
  EXPECT_NE(refused.status.message().find("ph\\xf6tos"), std::string::npos) << refused.status.message();
  EXPECT_NE(refused.status.message().find("not valid UTF-8"), std::string::npos) << refused.status.message();
  EXPECT_EQ(refused.shots_saved, 0);
  EXPECT_FALSE(SessionStore::Exists(tmp.Sub("t")));
}

TEST(SessionRecorderTest, ContinuingASessionWithBadValuesFailsClearly) {
  TempDir tmp;
  const std::string dir = tmp.Sub("s");
  SourceRegistry registry = ScriptedRegistry({FrameStep(Sharp(0)), FrameStep(Sharp(1)), FrameStep(Sharp(2))});
  RecordOptions first = Options("replay:x", dir);
  first.camera_params = "PINHOLE 300,300,160,120";
  first.count = 1;
  ASSERT_TRUE(RecordShots(first, registry, {}).status.ok());
  const std::string good = viewsphere_test::ReadText(dir + "/session.json");
  struct Case {
    std::string pointer;
    nlohmann::json value;
    std::string field;
  };
  for (const Case& c : std::vector<Case>{{"/intrinsics/params/0", 0.0, "intrinsics"},
                                         {"/intrinsics/params", nlohmann::json({300.0, 160.0}), "intrinsics"},
                                         {"/intrinsics/width", "abc", "intrinsics.width"},
                                         {"/shots/0/width", -320, "shots[0].width"},
                                         {"/options/app", "x", "options.app"}}) {
    SCOPED_TRACE(c.pointer);
    nlohmann::json m = nlohmann::json::parse(good);
    m[nlohmann::json::json_pointer(c.pointer)] = c.value;
    viewsphere_test::WriteBytes(dir + "/session.json", m.dump(2));
    RecordSummary summary = RecordShots(Options("replay:x", dir), registry, {});
    EXPECT_EQ(summary.status.code(), StatusCode::kCorrupt) << summary.status.ToString();
    EXPECT_NE(summary.status.message().find("session.json"), std::string::npos) << summary.status.message();
    EXPECT_NE(summary.status.message().find(c.field), std::string::npos) << summary.status.message();
    EXPECT_EQ(summary.shots_saved, 0);
    EXPECT_TRUE(fs::exists(dir + "/shots/0001.jpg"));
  }
  viewsphere_test::WriteBytes(dir + "/session.json", good);
  RecordSummary again = RecordShots(Options("replay:x", dir), registry, {});
  EXPECT_TRUE(again.status.ok()) << again.status.ToString();
  EXPECT_EQ(again.session_shots, 4);
}

}  // namespace
}  // namespace viewsphere
