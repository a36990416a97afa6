#include "capture/session_store.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <exiv2/exiv2.hpp>

#include "capture/exif.h"

namespace viewsphere {
namespace {

namespace fs = std::filesystem;

// A fresh folder under the test temp dir, removed afterwards.
class TempDir {
 public:
  TempDir() {
    std::string pattern = ::testing::TempDir() + "session_store_test_XXXXXX";
    char* made = ::mkdtemp(pattern.data());
    EXPECT_NE(made, nullptr);
    path_ = pattern;
  }
  ~TempDir() { fs::remove_all(path_); }
  const std::string& path() const { return path_; }
  std::string Sub(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
}

void AppendText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::app);
  out << text;
}

// A textured image that differs per `seed`.
cv::Mat TestImage(int seed, int width = 320, int height = 240) {
  cv::Mat image(height, width, CV_8UC3);
  cv::RNG rng(static_cast<uint64_t>(seed) + 1);
  rng.fill(image, cv::RNG::UNIFORM, 0, 255);
  cv::GaussianBlur(image, image, cv::Size(5, 5), 1.5);
  cv::circle(image, {width / 2, height / 2}, height / 4, cv::Scalar(seed * 37 % 255, 200, 30), -1);
  return image;
}

CameraIntrinsics TestIntrinsics() {
  CameraIntrinsics k;
  k.model = "PINHOLE";
  k.width = 320;
  k.height = 240;
  k.params = {400.0, 401.0, 160.0, 120.0};
  k.source = "user";
  return k;
}

SessionHeader TestHeader(bool with_intrinsics = true) {
  SessionHeader h;
  h.camera.uri = "aravis:Fake_1";
  h.camera.backend = "aravis";
  h.camera.model = "Fake";
  h.camera.serial = "GV01";
  h.camera.pixel_pitch_um = 3.45;
  if (with_intrinsics) h.intrinsics = TestIntrinsics();
  h.locked_controls["exposure_us"] = 10000.0;
  h.locked_controls["auto_exposure"] = false;
  h.options = {{"interval_s", 0.5}, {"count", 5}};
  return h;
}

ShotInput TestShot(int seed) {
  ShotInput in;
  in.image = TestImage(seed);
  in.timestamp_ns = 1000000000LL * seed;
  in.quality.sharpness = 100.0 + seed;
  in.quality.relative_sharpness = 1.0 + 0.01 * seed;
  return in;
}

std::unique_ptr<SessionStore> MustCreate(const std::string& dir, const SessionStoreOptions& options = {},
                                         bool with_intrinsics = true) {
  auto store = SessionStore::Create(dir, TestHeader(with_intrinsics), options);
  EXPECT_TRUE(store.ok()) << store.status().ToString();
  return store.ok() ? std::move(*store) : nullptr;
}

std::unique_ptr<SessionStore> MustOpen(const std::string& dir, const SessionStoreOptions& options = {}) {
  auto store = SessionStore::Open(dir, options);
  EXPECT_TRUE(store.ok()) << store.status().ToString();
  return store.ok() ? std::move(*store) : nullptr;
}

// Files ending in .tmp anywhere in the session.
std::vector<std::string> TempFiles(const std::string& dir) {
  std::vector<std::string> found;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.path().extension() == ".tmp") found.push_back(e.path().string());
  return found;
}

// The focal length in pixels COLMAP derives from a JPEG's EXIF (FocalLength *
// FocalPlaneXResolution / unit, with PixelXDimension = width), read with
// exiv2 directly: unsigned rationals with numerators >= 2^31 must stay positive.
double ColmapFocalPx(const std::string& path) {
  Exiv2::Image::AutoPtr image = Exiv2::ImageFactory::open(path);
  image->readMetadata();
  const Exiv2::ExifData& data = image->exifData();
  const auto get = [&data](const char* key) {
    auto it = data.findKey(Exiv2::ExifKey(key));
    EXPECT_TRUE(it != data.end()) << key;
    return it == data.end() ? 0.0 : static_cast<double>(it->toFloat(0));
  };
  const double unit = get("Exif.Photo.FocalPlaneResolutionUnit");
  const double unit_mm = unit == 2 ? 25.4 : unit == 3 ? 10.0 : unit == 4 ? 1.0 : 0.0;
  EXPECT_GT(unit_mm, 0.0);
  return get("Exif.Photo.FocalLength") * get("Exif.Photo.FocalPlaneXResolution") / unit_mm;
}

bool HasProblem(const SessionSnapshot& snap, SessionProblemKind kind, const std::string& file) {
  for (const SessionProblem& p : snap.problems)
    if (p.kind == kind && p.file == file) return true;
  return false;
}

TEST(SessionStoreTest, CreateAddReopenContinuesNumbering) {
  TempDir tmp;
  const std::string dir = tmp.Sub("s");
  {
    auto store = MustCreate(dir);
    ASSERT_TRUE(store);
    EXPECT_EQ(store->next_shot_id(), 1);
    for (int i = 1; i <= 3; ++i) {
      ShotRecord saved;
      ASSERT_TRUE(store->AddShot(TestShot(i), &saved).ok());
      EXPECT_EQ(saved.id, i);
      EXPECT_EQ(saved.file, ShotFileName(i));
      EXPECT_TRUE(fs::exists(dir + "/" + saved.file));
    }
    ASSERT_TRUE(store->Close().ok());
  }
  EXPECT_EQ(ShotFileName(3), "shots/0003.jpg");
  EXPECT_EQ(ShotFileName(12345), "shots/12345.jpg");
  auto store = MustOpen(dir);
  ASSERT_TRUE(store);
  ASSERT_EQ(store->shots().size(), 3u);
  EXPECT_EQ(store->next_shot_id(), 4);
  EXPECT_EQ(store->header().camera.uri, "aravis:Fake_1");
  ShotRecord saved;
  ASSERT_TRUE(store->AddShot(TestShot(4), &saved).ok());
  EXPECT_EQ(saved.file, "shots/0004.jpg");
  ASSERT_TRUE(store->Close().ok());

  SessionSnapshot snap = VerifySession(dir);
  EXPECT_TRUE(snap.status().ok()) << snap.status().ToString();
  ASSERT_EQ(snap.shots.size(), 4u);
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(snap.shots[i].id, i + 1);
    cv::Mat decoded = cv::imread(dir + "/" + snap.shots[i].file);
    EXPECT_EQ(decoded.cols, 320);
    EXPECT_EQ(decoded.rows, 240);
  }
  EXPECT_TRUE(snap.problems.empty());
}

TEST(SessionStoreTest, ManifestHoldsHeaderAndShots) {
  TempDir tmp;
  const std::string dir = tmp.Sub("s");
  auto store = MustCreate(dir);
  ASSERT_TRUE(store);
  ShotInput in = TestShot(7);
  in.source_name = "IMG_0007.JPG";
  in.subject_distance_m = 0.75;
  in.quality.verdict = "accept";
  in.quality.motion_px = 1.5;
  ASSERT_TRUE(store->AddShot(in).ok());
  ASSERT_TRUE(store->Close().ok());

  nlohmann::json m = nlohmann::json::parse(ReadText(dir + "/session.json"));
  EXPECT_EQ(m["format"], "viewsphere-session");
  EXPECT_EQ(m["schema_version"], kSessionSchemaVersion);
  EXPECT_EQ(m["journal_seq"], 1);
  EXPECT_FALSE(m["created"].get<std::string>().empty());
  EXPECT_EQ(m["camera"]["uri"], "aravis:Fake_1");
  EXPECT_EQ(m["camera"]["serial"], "GV01");
  EXPECT_DOUBLE_EQ(m["camera"]["pixel_pitch_um"].get<double>(), 3.45);
  EXPECT_EQ(m["intrinsics"]["model"], "PINHOLE");
  EXPECT_EQ(m["intrinsics"]["source"], "user");
  EXPECT_EQ(m["intrinsics"]["params"], nlohmann::json({400.0, 401.0, 160.0, 120.0}));
  EXPECT_DOUBLE_EQ(m["locked_controls"]["exposure_us"].get<double>(), 10000.0);
  EXPECT_EQ(m["locked_controls"]["auto_exposure"], false);
  EXPECT_EQ(m["options"]["count"], 5);
  ASSERT_EQ(m["shots"].size(), 1u);
  const nlohmann::json& s = m["shots"][0];
  EXPECT_EQ(s["id"], 1);
  EXPECT_EQ(s["file"], "shots/0001.jpg");
  EXPECT_EQ(s["width"], 320);
  EXPECT_EQ(s["height"], 240);
  EXPECT_EQ(s["timestamp_ns"], 7000000000LL);
  EXPECT_EQ(s["status"], "captured");
  EXPECT_EQ(s["source_name"], "IMG_0007.JPG");
  EXPECT_DOUBLE_EQ(s["subject_distance_m"].get<double>(), 0.75);
  EXPECT_DOUBLE_EQ(s["quality"]["sharpness"].get<double>(), 107.0);
  EXPECT_DOUBLE_EQ(s["quality"]["motion_px"].get<double>(), 1.5);
  EXPECT_EQ(s["bytes"].get<uint64_t>(), fs::file_size(dir + "/shots/0001.jpg"));
  EXPECT_EQ(s["checksum"].get<std::string>().size(), 16u);

  // The journal holds the same shot as one line.
  std::string journal = ReadText(dir + "/journal.jsonl");
  ASSERT_FALSE(journal.empty());
  EXPECT_EQ(journal.back(), '\n');
  nlohmann::json entry = nlohmann::json::parse(journal);
  EXPECT_EQ(entry["seq"], 1);
  EXPECT_EQ(entry["op"], "shot");
  EXPECT_EQ(entry["shot"], s);
}

TEST(SessionStoreTest, ShotExifGivesExactFocalPrior) {
  TempDir tmp;
  const std::string dir = tmp.Sub("s");
  auto store = MustCreate(dir);
  ASSERT_TRUE(store);
  ShotInput in = TestShot(1);
  in.subject_distance_m = 0.5;
  ASSERT_TRUE(store->AddShot(in).ok());
  auto exif = ReadExif(dir + "/shots/0001.jpg");
  ASSERT_TRUE(exif.ok()) << exif.status().ToString();
  ASSERT_TRUE(exif->focal_length_mm && exif->focal_plane_x_resolution && exif->FocalPlaneUnitMm());
  EXPECT_NEAR(ColmapFocalPx(dir + "/shots/0001.jpg"), 400.0, 1e-3);
  EXPECT_FALSE(exif->focal_length_35mm.has_value());
  EXPECT_EQ(exif->pixel_x_dimension, 320);
  EXPECT_EQ(exif->pixel_y_dimension, 240);
  ASSERT_TRUE(exif->subject_distance_m);
  EXPECT_NEAR(*exif->subject_distance_m, 0.5, 1e-6);
  ASSERT_TRUE(exif->datetime_original);
  EXPECT_EQ(exif->datetime_original->size(), 19u);
  EXPECT_TRUE(exif->make.has_value());
  EXPECT_TRUE(exif->model.has_value());

  // A shot of another size gets the intrinsics scaled to it.
  ShotInput big = TestShot(2);
  big.image = TestImage(2, 640, 480);
  ASSERT_TRUE(store->AddShot(big).ok());
  auto exif2 = ReadExif(dir + "/shots/0002.jpg");
  ASSERT_TRUE(exif2.ok());
  EXPECT_NEAR(ColmapFocalPx(dir + "/shots/0002.jpg"), 800.0, 1e-3);
  EXPECT_EQ(exif2->pixel_x_dimension, 640);
}

TEST(SessionStoreTest, ReplayedExifKeptWithoutIntrinsics) {
  TempDir tmp;
  ExifInfo source;
  source.make = "Canon";
  source.model = "EOS 5D";
  source.focal_length_mm = 24.0;
  source.focal_length_35mm = 24.0;
  source.datetime_original = "2020:01:02 03:04:05";
  source.iso = 200;
  {
    auto store = MustCreate(tmp.Sub("plain"), {}, /*with_intrinsics=*/false);
    ASSERT_TRUE(store);
    ShotInput in = TestShot(1);
    in.source_exif = source;
    ASSERT_TRUE(store->AddShot(in).ok());
    auto exif = ReadExif(tmp.Sub("plain/shots/0001.jpg"));
    ASSERT_TRUE(exif.ok());
    EXPECT_EQ(exif->make, "Canon");
    EXPECT_EQ(exif->model, "EOS 5D");
    EXPECT_NEAR(exif->focal_length_mm.value_or(0), 24.0, 1e-6);
    EXPECT_NEAR(exif->focal_length_35mm.value_or(0), 24.0, 1e-6);
    EXPECT_EQ(exif->datetime_original, "2020:01:02 03:04:05");
    EXPECT_NEAR(exif->iso.value_or(0), 200, 1e-6);
  }
  {
    // Given intrinsics replace the focal fields (and the 35 mm tag goes).
    auto store = MustCreate(tmp.Sub("given"));
    ASSERT_TRUE(store);
    ShotInput in = TestShot(1);
    in.source_exif = source;
    ASSERT_TRUE(store->AddShot(in).ok());
    auto exif = ReadExif(tmp.Sub("given/shots/0001.jpg"));
    ASSERT_TRUE(exif.ok());
    EXPECT_FALSE(exif->focal_length_35mm.has_value());
    EXPECT_NEAR(ColmapFocalPx(tmp.Sub("given/shots/0001.jpg")), 400.0, 1e-3);
    EXPECT_EQ(exif->datetime_original, "2020:01:02 03:04:05");
  }
}

TEST(SessionStoreTest, ManifestRewrittenAtCheckpointsAndNeverHalf) {
  TempDir tmp;
  const std::string dir = tmp.Sub("s");
  SessionStoreOptions options;
  options.checkpoint_every = 2;
  bool fail_manifest = false;
  options.fault_hook = [&](SessionWriteStep step, const std::string&) {
    return fail_manifest && step == SessionWriteStep::kManifestWrite ? EIO : 0;
  };
  auto store = MustCreate(dir, options);
  ASSERT_TRUE(store);
  auto manifest_shots = [&] { return nlohmann::json::parse(ReadText(dir + "/session.json"))["shots"].size(); };
  EXPECT_EQ(manifest_shots(), 0u);
  ASSERT_TRUE(store->AddShot(TestShot(1)).ok());
  ASSERT_TRUE(store->AddShot(TestShot(2)).ok());
  EXPECT_EQ(manifest_shots(), 0u);  // not yet: the journal holds them
  ASSERT_TRUE(store->AddShot(TestShot(3)).ok());
  EXPECT_EQ(manifest_shots(), 2u);  // checkpoint before the third
  // The journal alone is enough to read all three.
  EXPECT_EQ(VerifySession(dir).shots.size(), 3u);

  // A failed rewrite (half a file written) leaves the old manifest whole.
  const std::string before = ReadText(dir + "/session.json");
  fail_manifest = true;
  Status s = store->Checkpoint();
  EXPECT_EQ(s.code(), StatusCode::kIoError);
  EXPECT_EQ(ReadText(dir + "/session.json"), before);
  EXPECT_TRUE(TempFiles(dir).empty());
  fail_manifest = false;
  ASSERT_TRUE(store->Close().ok());
  EXPECT_EQ(manifest_shots(), 3u);
}

TEST(SessionStoreTest, TornJournalTailIgnoredAndTruncated) {
  TempDir tmp;
  const std::string dir = tmp.Sub("s");
  {
    auto store = MustCreate(dir);
    ASSERT_TRUE(store);
    ASSERT_TRUE(store->AddShot(TestShot(1)).ok());
    ASSERT_TRUE(store->AddShot(TestShot(2)).ok());
    ASSERT_TRUE(store->Close().ok());
  }
  // Only an unterminated last line is torn (a newline-terminated damaged
  // line is damage: see DamagedLastLineWithNewlineIsFatalAndKeepsTheShot).
  for (const std::string& torn : {std::string(R"({"seq":3,"op":"shot","shot":{"id":3,"fi)"),
                                 std::string(16, '\0'),  // zeroed tail of a crash
                                 std::string(R"({"seq":3,"op":"status","id":1,"status":"registered","reason":""})")}) {
    SCOPED_TRACE(torn);
    const std::string clean = ReadText(dir + "/journal.jsonl");
    AppendText(dir + "/journal.jsonl", torn);
    SessionSnapshot snap = VerifySession(dir);
    EXPECT_TRUE(snap.status().ok()) << snap.status().ToString();
    EXPECT_TRUE(HasProblem(snap, SessionProblemKind::kTornJournalTail, "journal.jsonl"));
    EXPECT_EQ(snap.journal_seq, 2u);
    ASSERT_EQ(snap.shots.size(), 2u);
    EXPECT_EQ(snap.shots[0].status, ShotStatus::kCaptured);  // the torn status line did not apply

    auto store = MustOpen(dir);
    ASSERT_TRUE(store);
    EXPECT_FALSE(store->recovery_notes().empty());
    ShotRecord saved;
    ASSERT_TRUE(store->AddShot(TestShot(3), &saved).ok());
    EXPECT_EQ(saved.id, 3);
    ASSERT_TRUE(store->Close().ok());
    // The torn bytes are gone: the journal is the clean prefix plus one line.
    std::string journal = ReadText(dir + "/journal.jsonl");
    ASSERT_GT(journal.size(), clean.size());
    EXPECT_EQ(journal.substr(0, clean.size()), clean);
    nlohmann::json added = nlohmann::json::parse(journal.substr(clean.size()));
    EXPECT_EQ(added["seq"], 3);
    SessionSnapshot after = VerifySession(dir);
    EXPECT_TRUE(after.status().ok()) << after.status().ToString();
    EXPECT_TRUE(after.problems.empty());
    EXPECT_EQ(after.shots.size(), 3u);
    // Back to two shots for the next variant.
    fs::remove_all(dir);
    auto again = MustCreate(dir);
    ASSERT_TRUE(again);
    ASSERT_TRUE(again->AddShot(TestShot(1)).ok());
    ASSERT_TRUE(again->AddShot(TestShot(2)).ok());
    ASSERT_TRUE(again->Close().ok());
  }
}

TEST(SessionStoreTest, OpenRemovesTempAndUnacknowledgedFiles) {
  TempDir tmp;
  const std::string dir = tmp.Sub("s");
  {
    auto store = MustCreate(dir);
    ASSERT_TRUE(store);
    ASSERT_TRUE(store->AddShot(TestShot(1)).ok());
    ASSERT_TRUE(store->Close().ok());
  }
  WriteText(dir + "/shots/0002.jpg.tmp", "half a jpeg");
  WriteText(dir + "/session.json.tmp", "{\"half\":");
  fs::copy_file(dir + "/shots/0001.jpg", dir + "/shots/0002.jpg");  // renamed, never journaled
  SessionSnapshot snap = VerifySession(dir);
  EXPECT_TRUE(snap.status().ok());
  EXPECT_TRUE(HasProblem(snap, SessionProblemKind::kLeftoverTemp, "shots/0002.jpg.tmp"));
  EXPECT_TRUE(HasProblem(snap, SessionProblemKind::kLeftoverTemp, "session.json.tmp"));
  EXPECT_TRUE(HasProblem(snap, SessionProblemKind::kUnacknowledgedShot, "shots/0002.jpg"));
  // Verify changes nothing.
  EXPECT_TRUE(fs::exists(dir + "/shots/0002.jpg.tmp"));

  auto store = MustOpen(dir);
  ASSERT_TRUE(store);
  EXPECT_EQ(store->recovery_notes().size(), 3u);
  EXPECT_TRUE(TempFiles(dir).empty());
  EXPECT_FALSE(fs::exists(dir + "/shots/0002.jpg"));
  EXPECT_EQ(store->next_shot_id(), 2);
  ASSERT_TRUE(store->AddShot(TestShot(2)).ok());
  ASSERT_TRUE(store->Close().ok());
  EXPECT_TRUE(VerifySession(dir).problems.empty());
}

// A closed session with three shots, for damaging.
std::string MakeThreeShotSession(const TempDir& tmp, const std::string& name) {
  const std::string dir = tmp.Sub(name);
  auto store = MustCreate(dir);
  for (int i = 1; i <= 3; ++i) EXPECT_TRUE(store->AddShot(TestShot(i)).ok());
  EXPECT_TRUE(store->Close().ok());
  return dir;
}

// The first fatal problem of `dir`, which must name `file`; Open must refuse it.
SessionProblem ExpectDamaged(const std::string& dir, SessionProblemKind kind, const std::string& file) {
  SessionSnapshot snap = VerifySession(dir);
  EXPECT_FALSE(snap.status().ok());
  SessionProblem first{};
  for (const SessionProblem& p : snap.problems)
    if (p.fatal) {
      first = p;
      break;
    }
  EXPECT_EQ(first.kind, kind) << first.message;
  EXPECT_EQ(first.file, file);
  EXPECT_NE(snap.status().message().find(file.empty() ? dir : file), std::string::npos) << snap.status().message();
  auto store = SessionStore::Open(dir, {});
  EXPECT_FALSE(store.ok());
  EXPECT_NE(store.status().message().find(file.empty() ? dir : file), std::string::npos)
      << store.status().ToString();
  return first;
}

TEST(SessionStoreTest, VerifyFindsEachKindOfDamage) {
  TempDir tmp;
  {
    std::string dir = MakeThreeShotSession(tmp, "missing");
    fs::remove(dir + "/shots/0002.jpg");
    ExpectDamaged(dir, SessionProblemKind::kMissingShot, "shots/0002.jpg");
    EXPECT_EQ(VerifySession(dir).status().code(), StatusCode::kCorrupt);
  }
  {
    std::string dir = MakeThreeShotSession(tmp, "garbage");
    WriteText(dir + "/shots/0003.jpg", "this is not a jpeg at all");
    ExpectDamaged(dir, SessionProblemKind::kUndecodableShot, "shots/0003.jpg");
  }
  {
    std::string dir = MakeThreeShotSession(tmp, "truncated");
    std::string data = ReadText(dir + "/shots/0001.jpg");
    WriteText(dir + "/shots/0001.jpg", data.substr(0, data.size() * 2 / 3));
    SessionSnapshot snap = VerifySession(dir);
    EXPECT_TRUE(HasProblem(snap, SessionProblemKind::kShotMismatch, "shots/0001.jpg") ||
                HasProblem(snap, SessionProblemKind::kUndecodableShot, "shots/0001.jpg"));
    EXPECT_EQ(snap.status().code(), StatusCode::kCorrupt);
  }
  {
    std::string dir = MakeThreeShotSession(tmp, "flipped");
    std::string data = ReadText(dir + "/shots/0002.jpg");
    data[data.size() / 2] = static_cast<char>(data[data.size() / 2] ^ 0x10);
    WriteText(dir + "/shots/0002.jpg", data);
    ExpectDamaged(dir, SessionProblemKind::kShotMismatch, "shots/0002.jpg");
  }
  {
    std::string dir = MakeThreeShotSession(tmp, "badjson");
    std::string text = ReadText(dir + "/session.json");
    WriteText(dir + "/session.json", text.substr(0, text.size() / 2));
    ExpectDamaged(dir, SessionProblemKind::kBadManifest, "session.json");
  }
  {
    std::string dir = MakeThreeShotSession(tmp, "schema");
    nlohmann::json m = nlohmann::json::parse(ReadText(dir + "/session.json"));
    m["schema_version"] = 99;
    WriteText(dir + "/session.json", m.dump());
    SessionProblem p = ExpectDamaged(dir, SessionProblemKind::kUnknownSchema, "session.json");
    EXPECT_NE(p.message.find("update viewsphere"), std::string::npos);
    EXPECT_EQ(VerifySession(dir).status().code(), StatusCode::kUnsupported);
  }
  {
    std::string dir = MakeThreeShotSession(tmp, "format");
    WriteText(dir + "/session.json", R"({"some": "other json"})");
    ExpectDamaged(dir, SessionProblemKind::kUnknownSchema, "session.json");
  }
  {
    std::string dir = MakeThreeShotSession(tmp, "shortjournal");
    std::string journal = ReadText(dir + "/journal.jsonl");
    WriteText(dir + "/journal.jsonl", journal.substr(0, journal.find('\n') + 1));
    ExpectDamaged(dir, SessionProblemKind::kJournalMismatch, "journal.jsonl");
  }
  {
    std::string dir = MakeThreeShotSession(tmp, "edited");
    nlohmann::json m = nlohmann::json::parse(ReadText(dir + "/session.json"));
    m["shots"][1]["status"] = "registered";
    WriteText(dir + "/session.json", m.dump());
    ExpectDamaged(dir, SessionProblemKind::kJournalMismatch, "session.json");
  }
  {
    std::string dir = MakeThreeShotSession(tmp, "badline");
    std::string journal = ReadText(dir + "/journal.jsonl");
    size_t first = journal.find('\n');
    WriteText(dir + "/journal.jsonl", journal.substr(0, first + 1) + "garbage\n" + journal.substr(first + 1));
    ExpectDamaged(dir, SessionProblemKind::kBadJournal, "journal.jsonl");
  }
  {
    fs::create_directories(tmp.Sub("empty"));
    SessionSnapshot snap = VerifySession(tmp.Sub("empty"));
    EXPECT_EQ(snap.status().code(), StatusCode::kNotFound);
    EXPECT_NE(snap.status().message().find("not a viewsphere session"), std::string::npos);
    EXPECT_EQ(VerifySession(tmp.Sub("nonexistent")).status().code(), StatusCode::kNotFound);
    EXPECT_EQ(SessionStore::Open(tmp.Sub("empty"), {}).status().code(), StatusCode::kNotFound);
  }
}

// Injects `err` at the first occurrence of `step` while armed.
struct OneFault {
  OneFault(SessionWriteStep s, int e) : step(s), err(e) {}
  SessionWriteStep step;
  int err;
  bool armed = false;
  int fired = 0;
  std::string path;
  SessionFaultHook Hook() {
    return [this](SessionWriteStep s, const std::string& p) {
      if (!armed || s != step) return 0;
      armed = false;
      ++fired;
      path = p;
      return err;
    };
  }
};

TEST(SessionStoreTest, NoSpaceAtEveryWriteStepKeepsSessionConsistent) {
  for (int i = 0; i < kNumSessionWriteSteps; ++i) {
    const auto step = static_cast<SessionWriteStep>(i);
    SCOPED_TRACE(SessionWriteStepName(step));
    TempDir tmp;
    const std::string dir = tmp.Sub("s");
    OneFault fault(step, ENOSPC);
    SessionStoreOptions options;
    options.checkpoint_every = 1;  // every AddShot after the first starts with a manifest rewrite
    options.fault_hook = fault.Hook();
    auto store = MustCreate(dir, options);
    ASSERT_TRUE(store);
    ASSERT_TRUE(store->AddShot(TestShot(1)).ok());
    ASSERT_TRUE(store->AddShot(TestShot(2)).ok());
    const std::string shot1 = ReadText(dir + "/shots/0001.jpg");

    fault.armed = true;
    Status s = store->AddShot(TestShot(3));
    ASSERT_EQ(fault.fired, 1);
    EXPECT_EQ(s.code(), StatusCode::kNoSpace) << s.ToString();
    EXPECT_NE(s.message().find(fault.path), std::string::npos) << s.message();
    EXPECT_NE(s.message().find("free some space"), std::string::npos);
    EXPECT_NE(s.message().find("--session"), std::string::npos);
    EXPECT_EQ(store->shots().size(), 2u);
    EXPECT_EQ(store->next_shot_id(), 3);

    // On disk (read-only view, as after a crash now): two shots, intact.
    SessionSnapshot snap = VerifySession(dir);
    EXPECT_TRUE(snap.status().ok()) << snap.status().ToString();
    ASSERT_EQ(snap.shots.size(), 2u);
    EXPECT_EQ(ReadText(dir + "/shots/0001.jpg"), shot1);
    EXPECT_FALSE(fs::exists(dir + "/shots/0003.jpg"));
    EXPECT_TRUE(TempFiles(dir).empty());
    EXPECT_FALSE(nlohmann::json::parse(ReadText(dir + "/session.json"), nullptr, false).is_discarded());

    // Space freed: the same store goes on with the same number.
    ShotRecord saved;
    ASSERT_TRUE(store->AddShot(TestShot(3), &saved).ok());
    EXPECT_EQ(saved.id, 3);
    ASSERT_TRUE(store->Close().ok());
    SessionSnapshot after = VerifySession(dir);
    EXPECT_TRUE(after.status().ok()) << after.status().ToString();
    EXPECT_TRUE(after.problems.empty());
    EXPECT_EQ(after.shots.size(), 3u);
  }
}

TEST(SessionStoreTest, IoErrorIsReportedAsIoError) {
  TempDir tmp;
  OneFault fault(SessionWriteStep::kJournalFsync, EIO);
  SessionStoreOptions options;
  options.fault_hook = fault.Hook();
  auto store = MustCreate(tmp.Sub("s"), options);
  ASSERT_TRUE(store);
  fault.armed = true;
  Status s = store->AddShot(TestShot(1));
  EXPECT_EQ(s.code(), StatusCode::kIoError);
  EXPECT_NE(s.message().find("journal.jsonl"), std::string::npos);
  ASSERT_TRUE(store->Close().ok());
  SessionSnapshot snap = VerifySession(tmp.Sub("s"));
  EXPECT_TRUE(snap.status().ok());
  EXPECT_TRUE(snap.shots.empty());
  EXPECT_TRUE(snap.problems.empty());
}

TEST(SessionStoreTest, SecondWriterIsBusy) {
  TempDir tmp;
  const std::string dir = tmp.Sub("s");
  auto first = MustCreate(dir);
  ASSERT_TRUE(first);
  auto second = SessionStore::Open(dir, {});
  ASSERT_FALSE(second.ok());
  EXPECT_EQ(second.status().code(), StatusCode::kBusy);
  EXPECT_NE(second.status().message().find(dir), std::string::npos);
  EXPECT_NE(second.status().message().find(std::to_string(::getpid())), std::string::npos);
  auto again = SessionStore::Create(dir, TestHeader(), {});
  EXPECT_EQ(again.status().code(), StatusCode::kBusy);
  // Reading is allowed while it records.
  EXPECT_TRUE(VerifySession(dir).status().ok());
  ASSERT_TRUE(first->Close().ok());
  EXPECT_TRUE(SessionStore::Open(dir, {}).ok());
}

TEST(SessionStoreTest, StatusUpdatesAndHeaderPersist) {
  TempDir tmp;
  const std::string dir = tmp.Sub("s");
  {
    auto store = MustCreate(dir);
    ASSERT_TRUE(store);
    ASSERT_TRUE(store->AddShot(TestShot(1)).ok());
    ASSERT_TRUE(store->AddShot(TestShot(2)).ok());
    ASSERT_TRUE(store->UpdateShotStatus(2, ShotStatus::kFailed, "no matches").ok());
    EXPECT_EQ(store->UpdateShotStatus(9, ShotStatus::kRegistered, "").code(), StatusCode::kNotFound);
    ASSERT_TRUE(store->Close().ok());
  }
  {
    // From the journal alone (session.json lags behind).
    SessionSnapshot snap = VerifySession(dir);
    ASSERT_EQ(snap.shots.size(), 2u);
    auto store = MustOpen(dir);
    ASSERT_TRUE(store);
    ASSERT_EQ(store->shots().size(), 2u);
    EXPECT_EQ(store->shots()[1].status, ShotStatus::kFailed);
    EXPECT_EQ(store->shots()[1].reason, "no matches");
    ASSERT_TRUE(store->UpdateShotStatus(1, ShotStatus::kRegistered, "").ok());
    SessionHeader header = store->header();
    header.camera.uri = "folder:/tmp/x";
    ASSERT_TRUE(store->SetHeader(header).ok());
    ASSERT_TRUE(store->Close().ok());
  }
  nlohmann::json m = nlohmann::json::parse(ReadText(dir + "/session.json"));
  EXPECT_EQ(m["shots"][0]["status"], "registered");
  EXPECT_EQ(m["shots"][1]["status"], "failed");
  EXPECT_EQ(m["shots"][1]["reason"], "no matches");
  EXPECT_EQ(m["camera"]["uri"], "folder:/tmp/x");
  EXPECT_TRUE(VerifySession(dir).problems.empty());
}

TEST(SessionStoreTest, RemovedShotsAreReadBackFromJournalAndManifestWithTheirFile) {
  TempDir tmp;
  const std::string dir = tmp.Sub("s");
  {
    auto store = MustCreate(dir);
    ASSERT_TRUE(store);
    ASSERT_TRUE(store->AddShot(TestShot(1)).ok());
    ASSERT_TRUE(store->AddShot(TestShot(2)).ok());
    ASSERT_TRUE(store->UpdateShotStatus(2, ShotStatus::kRemoved, kRemovedByPersonReason).ok());
    ASSERT_TRUE(store->Close().ok());
  }
  SessionSnapshot snap = VerifySession(dir);
  ASSERT_TRUE(snap.status().ok()) << snap.status().ToString();
  ASSERT_EQ(snap.shots.size(), 2u);
  EXPECT_EQ(snap.shots[1].status, ShotStatus::kRemoved);
  EXPECT_EQ(snap.shots[1].reason, "removed by the person");
  {
    auto store = MustOpen(dir);
    ASSERT_TRUE(store);
    EXPECT_EQ(store->shots()[1].status, ShotStatus::kRemoved);
    EXPECT_EQ(store->next_shot_id(), 3) << "a removed shot keeps its id";
    ASSERT_TRUE(store->Close().ok());
  }
  const nlohmann::json m = nlohmann::json::parse(ReadText(dir + "/session.json"));
  EXPECT_EQ(m["shots"][1]["status"], "removed");
  EXPECT_TRUE(fs::is_regular_file(dir + "/" + ShotFileName(2)));
  EXPECT_EQ(ParseShotStatus("removed"), ShotStatus::kRemoved);
  EXPECT_STREQ(ShotStatusName(ShotStatus::kRemoved), "removed");
}

TEST(SessionStoreTest, CreateRefusesExistingAndReusesInterruptedCreation) {
  TempDir tmp;
  const std::string dir = MakeThreeShotSession(tmp, "s");
  auto again = SessionStore::Create(dir, TestHeader(), {});
  EXPECT_EQ(again.status().code(), StatusCode::kFailedPrecondition);
  bool created = true;
  auto opened = SessionStore::OpenOrCreate(dir, TestHeader(), {}, &created);
  ASSERT_TRUE(opened.ok());
  EXPECT_FALSE(created);
  EXPECT_EQ((*opened)->shots().size(), 3u);
  ASSERT_TRUE((*opened)->Close().ok());

  // A creation killed before session.json existed: empty journal and shots/.
  const std::string half = tmp.Sub("half");
  fs::create_directories(half + "/shots");
  WriteText(half + "/journal.jsonl", "");
  WriteText(half + "/session.json.tmp", "{");
  EXPECT_EQ(VerifySession(half).status().code(), StatusCode::kCorrupt);  // journal but no manifest
  auto store = SessionStore::OpenOrCreate(half, TestHeader(), {}, &created);
  ASSERT_TRUE(store.ok()) << store.status().ToString();
  EXPECT_TRUE(created);
  EXPECT_TRUE(TempFiles(half).empty());

  // A folder with shots but no session.json is not silently reused.
  const std::string foreign = tmp.Sub("foreign");
  fs::create_directories(foreign + "/shots");
  WriteText(foreign + "/shots/0001.jpg", "x");
  EXPECT_EQ(SessionStore::Create(foreign, TestHeader(), {}).status().code(), StatusCode::kCorrupt);
}

TEST(SessionStoreTest, OptionsCheck) {
  SessionStoreOptions options;
  EXPECT_TRUE(options.Check().ok());
  options.jpeg_quality = 0;
  EXPECT_EQ(options.Check().code(), StatusCode::kInvalidArgument);
  options.jpeg_quality = 90;
  options.checkpoint_every = 0;
  EXPECT_EQ(options.Check().code(), StatusCode::kInvalidArgument);
}

// ---- Bad input read from disk or given by callers -----------------------------

// The message of the first fatal problem of `dir`; Open must refuse it with the same words.
std::string FatalMessage(const std::string& dir) {
  SessionSnapshot snap = VerifySession(dir);
  EXPECT_FALSE(snap.status().ok());
  auto store = SessionStore::Open(dir, {});
  EXPECT_FALSE(store.ok());
  if (!store.ok()) {
    EXPECT_EQ(store.status().message(), snap.status().message());
  }
  return snap.status().message();
}

bool Contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

TEST(SessionStoreTest, DamagedLastLineWithNewlineIsFatalAndKeepsTheShot) {
  for (const std::string variant : {"half", "zeroed", "edited"}) {
    SCOPED_TRACE(variant);
    TempDir tmp;
    const std::string dir = tmp.Sub("s");
    std::string manifest_after_two;
    {
      auto store = MustCreate(dir);
      ASSERT_TRUE(store);
      ASSERT_TRUE(store->AddShot(TestShot(1)).ok());
      ASSERT_TRUE(store->AddShot(TestShot(2)).ok());
      ASSERT_TRUE(store->Checkpoint().ok());
      manifest_after_two = ReadText(dir + "/session.json");
      ASSERT_TRUE(store->AddShot(TestShot(3)).ok());  // acknowledged: its line is on disk
      ASSERT_TRUE(store->Close().ok());
    }
    // As after a crash before the next checkpoint: session.json knows two shots.
    WriteText(dir + "/session.json", manifest_after_two);
    std::string journal = ReadText(dir + "/journal.jsonl");
    ASSERT_EQ(journal.back(), '\n');
    const size_t start = journal.rfind('\n', journal.size() - 2) + 1;
    std::string line = journal.substr(start, journal.size() - 1 - start);
    if (variant == "half") line = line.substr(0, line.size() / 2);
    else if (variant == "zeroed") std::fill(line.begin() + 10, line.begin() + 40, '\0');
    else line[0] = '#';
    WriteText(dir + "/journal.jsonl", journal.substr(0, start) + line + "\n");

    SessionSnapshot snap = VerifySession(dir);
    EXPECT_TRUE(HasProblem(snap, SessionProblemKind::kBadJournal, "journal.jsonl"));
    EXPECT_FALSE(HasProblem(snap, SessionProblemKind::kTornJournalTail, "journal.jsonl"));
    EXPECT_FALSE(HasProblem(snap, SessionProblemKind::kUnacknowledgedShot, "shots/0003.jpg"));
    EXPECT_EQ(snap.status().code(), StatusCode::kCorrupt);
    const std::string message = FatalMessage(dir);
    EXPECT_TRUE(Contains(message, "journal.jsonl")) << message;
    EXPECT_TRUE(Contains(message, "line 3")) << message;
    EXPECT_TRUE(Contains(message, "backup")) << message;
    // Continuing the recording refuses; the acknowledged shot is still there.
    auto store = SessionStore::Open(dir, {});
    EXPECT_FALSE(store.ok());
    EXPECT_EQ(store.status().code(), StatusCode::kCorrupt);
    EXPECT_TRUE(fs::exists(dir + "/shots/0003.jpg"));
  }
}

TEST(SessionStoreTest, ShotFilesTheJournalDoesNotExpectAreNeverDeleted) {
  TempDir tmp;
  const std::string dir = MakeThreeShotSession(tmp, "s");
  // Shot 4 would be the one save that can be interrupted; 7 or a second 2 cannot.
  fs::copy_file(dir + "/shots/0001.jpg", dir + "/shots/0007.jpg");
  fs::copy_file(dir + "/shots/0001.jpg", dir + "/shots/00002.jpg");
  SessionSnapshot snap = VerifySession(dir);
  EXPECT_TRUE(HasProblem(snap, SessionProblemKind::kUnacknowledgedShot, "shots/0007.jpg"));
  const std::string message = FatalMessage(dir);
  EXPECT_TRUE(Contains(message, "shots/0007.jpg")) << message;
  EXPECT_TRUE(fs::exists(dir + "/shots/0007.jpg"));
  EXPECT_TRUE(fs::exists(dir + "/shots/00002.jpg"));
  fs::remove(dir + "/shots/0007.jpg");
  fs::copy_file(dir + "/shots/0001.jpg", dir + "/shots/0004.jpg");
  auto store = MustOpen(dir);
  ASSERT_TRUE(store);
  EXPECT_FALSE(fs::exists(dir + "/shots/0004.jpg"));  // the interrupted save's file
  EXPECT_TRUE(fs::exists(dir + "/shots/00002.jpg"));  // not a name the store writes: left alone
  ASSERT_TRUE(store->Close().ok());
}

TEST(SessionStoreTest, NamesThatAreNotUtf8AreRefusedClearly) {
  TempDir tmp;
  const std::string dir = tmp.Sub("s");
  auto store = MustCreate(dir);
  ASSERT_TRUE(store);
  ShotInput bad = TestShot(1);
  bad.source_name = "img\xff.jpg";
  Status added = store->AddShot(bad);
  EXPECT_EQ(added.code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(added.message(), "img\\xff.jpg")) << added.message();
  EXPECT_TRUE(Contains(added.message(), "not valid UTF-8")) << added.message();
  EXPECT_TRUE(Contains(added.message(), "rename")) << added.message();
  EXPECT_FALSE(fs::exists(dir + "/shots/0001.jpg"));
  ShotInput bad_reason = TestShot(1);
  bad_reason.reason = "blur \xc3";
  EXPECT_EQ(store->AddShot(bad_reason).code(), StatusCode::kInvalidArgument);
  // The store goes on.
  ShotRecord saved;
  ASSERT_TRUE(store->AddShot(TestShot(1), &saved).ok());
  EXPECT_EQ(saved.id, 1);
  EXPECT_EQ(store->UpdateShotStatus(1, ShotStatus::kFailed, "bad \xfe byte").code(), StatusCode::kInvalidArgument);
  SessionHeader header = store->header();
  header.camera.model = "walk\xff";
  Status set = store->SetHeader(header);
  EXPECT_EQ(set.code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(set.message(), "camera.model")) << set.message();
  EXPECT_TRUE(Contains(set.message(), "walk\\xff")) << set.message();
  EXPECT_EQ(store->header().camera.model, "Fake");
  ASSERT_TRUE(store->Close().ok());
  SessionSnapshot snap = VerifySession(dir);
  EXPECT_TRUE(snap.status().ok()) << snap.status().ToString();
  EXPECT_TRUE(snap.problems.empty());
  EXPECT_EQ(snap.shots.size(), 1u);

  // Headers are checked before anything is created.
  SessionHeader odd = TestHeader();
  odd.options = {{"app", {{"command", "replay"}, {"folder", "/data/w\xe9lk"}}}};
  auto created = SessionStore::Create(tmp.Sub("t"), odd, {});
  ASSERT_FALSE(created.ok());
  EXPECT_EQ(created.status().code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(created.status().message(), "options.app.folder")) << created.status().message();
  EXPECT_TRUE(Contains(created.status().message(), "/data/w\\xe9lk")) << created.status().message();
  EXPECT_FALSE(SessionStore::Exists(tmp.Sub("t")));
  odd = TestHeader();
  odd.locked_controls["gain\xff"] = 1.0;
  EXPECT_EQ(SessionStore::Create(tmp.Sub("u"), odd, {}).status().code(), StatusCode::kInvalidArgument);

  // The session folder's own name is never written into the JSON files.
  const std::string odd_dir = tmp.Sub("s\xff");
  {
    auto odd_store = MustCreate(odd_dir);
    ASSERT_TRUE(odd_store);
    ASSERT_TRUE(odd_store->AddShot(TestShot(1)).ok());
    ASSERT_TRUE(odd_store->Close().ok());
  }
  EXPECT_TRUE(VerifySession(odd_dir).status().ok());
  auto reopened = MustOpen(odd_dir);
  ASSERT_TRUE(reopened);
  EXPECT_EQ(reopened->shots().size(), 1u);
}

TEST(SessionStoreTest, CreateRefusesHeadersThatCouldNotBeReadBack) {
  TempDir tmp;
  const auto refused = [&tmp](const SessionHeader& header, const std::string& field) {
    auto created = SessionStore::Create(tmp.Sub("s"), header, {});
    EXPECT_FALSE(created.ok()) << field;
    EXPECT_EQ(created.status().code(), StatusCode::kInvalidArgument);
    EXPECT_TRUE(Contains(created.status().message(), field)) << created.status().message();
    EXPECT_FALSE(SessionStore::Exists(tmp.Sub("s")));
  };
  SessionHeader h = TestHeader();
  h.intrinsics->params[0] = 0.0;
  refused(h, "intrinsics");
  h = TestHeader();
  h.intrinsics->params = {400.0, 160.0};
  refused(h, "intrinsics");
  h = TestHeader();
  h.intrinsics->params[2] = std::nan("");
  refused(h, "intrinsics");
  h = TestHeader();
  h.intrinsics->width = -320;
  refused(h, "intrinsics");
  h = TestHeader();
  h.camera.pixel_pitch_um = std::nan("");
  refused(h, "camera.pixel_pitch_um");
  h = TestHeader();
  h.camera.pixel_pitch_um = -2.0;
  refused(h, "camera.pixel_pitch_um");
  h = TestHeader();
  h.locked_controls["gain_db"] = std::numeric_limits<double>::infinity();
  refused(h, "locked_controls.gain_db");
  h = TestHeader();
  h.options = nlohmann::json::array({1, 2});
  refused(h, "options");
  h = TestHeader();
  h.options = {{"app", {{"command", "replay"}, {"strict", "yes"}}}};
  refused(h, "options.app.strict");
  // SetHeader keeps the old header on a refusal.
  auto store = MustCreate(tmp.Sub("s"));
  ASSERT_TRUE(store);
  h = TestHeader();
  h.intrinsics->params[1] = -5.0;
  EXPECT_EQ(store->SetHeader(h).code(), StatusCode::kInvalidArgument);
  EXPECT_DOUBLE_EQ(store->header().intrinsics->fy(), 401.0);
  ASSERT_TRUE(store->AddShot(TestShot(1)).ok());
  ASSERT_TRUE(store->Close().ok());
}

TEST(SessionStoreTest, WrongValuesInManifestNameFileAndField) {
  TempDir tmp;
  struct Case {
    std::string pointer;  // JSON pointer into session.json
    nlohmann::json value;
    std::string field;    // must appear in the message
  };
  const std::vector<Case> cases = {
      {"/shots/1/width", "abc", "shots[1].width"},
      {"/shots/0/height", -240, "shots[0].height"},
      {"/shots/0/width", 2.5, "shots[0].width"},
      {"/shots/0/width", 1LL << 40, "shots[0].width"},
      {"/shots/0/bytes", -5, "shots[0].bytes"},
      {"/shots/0/id", "1", "shots[0].id"},
      {"/shots/2/id", 1000000000, "shots[2].id"},
      {"/shots/0/timestamp_ns", "soon", "shots[0].timestamp_ns"},
      {"/shots/0/quality/sharpness", "sharp", "shots[0].quality.sharpness"},
      {"/shots/0/quality", 3, "shots[0].quality"},
      {"/shots/0/subject_distance_m", "near", "shots[0].subject_distance_m"},
      {"/shots/2/status", 1, "shots[2].status"},
      {"/shots/2/status", "lost", "shots[2].status"},
      {"/shots/2/checksum", 12, "shots[2].checksum"},
      {"/shots", nlohmann::json::object(), "shots"},
      {"/created", 5, "created"},
      {"/schema_version", "1", "schema_version"},
      {"/journal_seq", -1, "journal_seq"},
      {"/camera", "aravis", "camera"},
      {"/camera/uri", 5, "camera.uri"},
      {"/camera/pixel_pitch_um", -1.0, "camera.pixel_pitch_um"},
      {"/camera/pixel_pitch_um", "3.45", "camera.pixel_pitch_um"},
      {"/intrinsics", "PINHOLE", "intrinsics"},
      {"/intrinsics/width", "abc", "intrinsics.width"},
      {"/intrinsics/width", -320, "intrinsics"},
      {"/intrinsics/height", 0, "intrinsics"},
      {"/intrinsics/params/0", 0.0, "intrinsics"},        // focal <= 0
      {"/intrinsics/params/1", -401.0, "intrinsics"},
      {"/intrinsics/params", nlohmann::json({400.0, 401.0, 160.0}), "intrinsics"},  // PINHOLE needs 4
      {"/intrinsics/params/2", nullptr, "intrinsics.params"},  // how NaN is written
      {"/intrinsics/params", "400,401,160,120", "intrinsics.params"},
      {"/intrinsics/model", "FISHEYE9", "intrinsics"},
      {"/intrinsics/source", 3, "intrinsics.source"},
      {"/locked_controls", nlohmann::json::array(), "locked_controls"},
      {"/locked_controls/exposure_us", nullptr, "locked_controls.exposure_us"},
      {"/locked_controls/exposure_us", nlohmann::json::array({1}), "locked_controls.exposure_us"},
      {"/options", "x", "options"},
      {"/options/camera_params", 5, "options.camera_params"},
      {"/options/camera", false, "options.camera"},
      {"/options/app", "replay", "options.app"},
      {"/options/app", {{"command", "replay"}, {"folder", 5}}, "options.app.folder"},
      {"/options/app", {{"command", 1}}, "options.app.command"},
      {"/options/app", {{"command", "replay"}, {"strict", "yes"}}, "options.app.strict"},
      {"/options/app", {{"command", "replay"}, {"quality_gate", 1}}, "options.app.quality_gate"},
      {"/options/app", {{"command", "demo"}, {"width", "wide"}}, "options.app.width"},
      {"/options/app", {{"command", "demo"}, {"height", -480}}, "options.app.height"},
      {"/options/app", {{"command", "demo"}, {"max_shots", "all"}}, "options.app.max_shots"},
      {"/options/app", {{"command", "demo"}, {"focal_px", "long"}}, "options.app.focal_px"},
      {"/options/app", {{"command", "demo"}, {"focal_px", -560.0}}, "options.app.focal_px"},
      {"/options/app", {{"command", "demo"}, {"seed", "lucky"}}, "options.app.seed"},
      {"/options/app", {{"command", "demo"}, {"guided", "no"}}, "options.app.guided"},
      {"/options/app", {{"command", "demo"}, {"object", 2}}, "options.app.object"},
  };
  const std::string dir = MakeThreeShotSession(tmp, "s");
  const std::string good = ReadText(dir + "/session.json");
  for (const Case& c : cases) {
    SCOPED_TRACE(c.pointer + " = " + c.value.dump());
    nlohmann::json m = nlohmann::json::parse(good);
    m[nlohmann::json::json_pointer(c.pointer)] = c.value;
    WriteText(dir + "/session.json", m.dump(2));
    SessionSnapshot snap = VerifySession(dir);
    EXPECT_EQ(snap.status().code(), StatusCode::kCorrupt);
    EXPECT_TRUE(HasProblem(snap, SessionProblemKind::kBadManifest, "session.json"));
    const std::string message = FatalMessage(dir);
    EXPECT_TRUE(Contains(message, "session.json")) << message;
    EXPECT_TRUE(Contains(message, c.field)) << message;
  }
  // Good values of the app options the commands write stay readable.
  nlohmann::json m = nlohmann::json::parse(good);
  m["options"]["app"] = {{"command", "demo"}, {"seed", 3},         {"person_seed", 4}, {"object", "weak-top"},
                         {"guided", false},   {"max_shots", 20},   {"width", 640},     {"height", 480},
                         {"focal_px", 560.0}, {"extra", {1, "x"}}};
  WriteText(dir + "/session.json", m.dump(2));
  SessionSnapshot snap = VerifySession(dir);
  EXPECT_TRUE(snap.status().ok()) << snap.status().ToString();
  EXPECT_EQ(snap.header.options["app"]["seed"], 3);
  WriteText(dir + "/session.json", good);
  EXPECT_TRUE(VerifySession(dir).problems.empty());
}

TEST(SessionStoreTest, WrongValuesInJournalNameFileLineAndField) {
  TempDir tmp;
  const std::string dir = tmp.Sub("s");
  {
    SessionStoreOptions options;
    options.checkpoint_every = 100;  // session.json stays at the creation: the journal holds the shots
    auto store = MustCreate(dir, options);
    ASSERT_TRUE(store);
    ASSERT_TRUE(store->AddShot(TestShot(1)).ok());
    ASSERT_TRUE(store->AddShot(TestShot(2)).ok());
    ASSERT_TRUE(store->UpdateShotStatus(2, ShotStatus::kFailed, "no matches").ok());
  }
  const std::string manifest = ReadText(dir + "/session.json");
  std::string journal = ReadText(dir + "/journal.jsonl");
  std::vector<nlohmann::json> lines;
  for (size_t pos = 0; pos < journal.size();) {
    size_t nl = journal.find('\n', pos);
    lines.push_back(nlohmann::json::parse(journal.substr(pos, nl - pos)));
    pos = nl + 1;
  }
  ASSERT_EQ(lines.size(), 3u);
  // Close checkpointed; the checks below need session.json from before the shots.
  nlohmann::json m = nlohmann::json::parse(manifest);
  m["journal_seq"] = 0;
  m["shots"] = nlohmann::json::array();
  const std::string early_manifest = m.dump(2);
  struct Case {
    size_t line;
    std::string pointer;
    nlohmann::json value;
    std::string field;
  };
  const std::vector<Case> cases = {
      {1, "/shot/width", "abc", "shot.width"},
      {1, "/shot/height", -1, "shot.height"},
      {2, "/shot/bytes", "many", "shot.bytes"},
      {2, "/op", 3, "op"},
      {3, "/id", "2", "id"},
      {3, "/status", nullptr, "status"},
      {3, "/reason", 5, "reason"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.pointer + " = " + c.value.dump());
    std::string text;
    for (size_t i = 0; i < lines.size(); ++i) {
      nlohmann::json entry = lines[i];
      if (i + 1 == c.line) entry[nlohmann::json::json_pointer(c.pointer)] = c.value;
      text += entry.dump() + "\n";
    }
    WriteText(dir + "/journal.jsonl", text);
    WriteText(dir + "/session.json", early_manifest);
    SessionSnapshot snap = VerifySession(dir);
    EXPECT_TRUE(HasProblem(snap, SessionProblemKind::kBadJournal, "journal.jsonl"));
    const std::string message = FatalMessage(dir);
    EXPECT_TRUE(Contains(message, "journal.jsonl")) << message;
    EXPECT_TRUE(Contains(message, "line " + std::to_string(c.line))) << message;
    EXPECT_TRUE(Contains(message, c.field)) << message;
    EXPECT_TRUE(fs::exists(dir + "/shots/0001.jpg"));
    EXPECT_TRUE(fs::exists(dir + "/shots/0002.jpg"));
  }
}

TEST(SessionStoreTest, NotFiniteQualityIsStoredAndReadBack) {
  TempDir tmp;
  const std::string dir = tmp.Sub("s");
  {
    auto store = MustCreate(dir);
    ASSERT_TRUE(store);
    ShotInput in = TestShot(1);
    in.quality.relative_sharpness = std::nan("");
    in.quality.motion_px = std::numeric_limits<double>::infinity();
    in.subject_distance_m = std::nan("");
    ASSERT_TRUE(store->AddShot(in).ok());
    ASSERT_TRUE(store->Close().ok());
  }
  SessionSnapshot snap = VerifySession(dir);
  ASSERT_TRUE(snap.status().ok()) << snap.status().ToString();
  ASSERT_EQ(snap.shots.size(), 1u);
  EXPECT_TRUE(std::isnan(snap.shots[0].quality.relative_sharpness));
  EXPECT_TRUE(std::isnan(snap.shots[0].quality.motion_px));
  EXPECT_FALSE(snap.shots[0].subject_distance_m.has_value());
  EXPECT_DOUBLE_EQ(snap.shots[0].quality.sharpness, 101.0);
  auto store = MustOpen(dir);
  ASSERT_TRUE(store);
  ASSERT_TRUE(store->AddShot(TestShot(2)).ok());
  ASSERT_TRUE(store->Close().ok());
}

TEST(SessionStoreTest, EmptyShotFileIsReportedWithoutDecoding) {
  TempDir tmp;
  const std::string dir = MakeThreeShotSession(tmp, "empty");
  WriteText(dir + "/shots/0002.jpg", "");
  SessionProblem p = ExpectDamaged(dir, SessionProblemKind::kUndecodableShot, "shots/0002.jpg");
  EXPECT_TRUE(Contains(p.message, "is empty")) << p.message;
}

TEST(SessionStoreTest, HugeShotFileIsReportedWithoutReadingIt) {
  TempDir tmp;
  {
    const std::string dir = MakeThreeShotSession(tmp, "huge");
    const std::string path = dir + "/shots/0003.jpg";
    const int fd = ::open(path.c_str(), O_WRONLY);
    ASSERT_GE(fd, 0);
    ASSERT_EQ(::ftruncate(fd, (off_t{1} << 31) + 4096), 0);  // sparse: costs no disk
    ::close(fd);
    const auto start = std::chrono::steady_clock::now();
    SessionProblem p = ExpectDamaged(dir, SessionProblemKind::kShotMismatch, "shots/0003.jpg");
    EXPECT_TRUE(Contains(p.message, "2147487744 bytes")) << p.message;
    EXPECT_TRUE(Contains(p.message, "GiB")) << p.message;
    // Not read into memory: three checks of a 2 GiB file in well under a second each.
    EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(3));
    fs::remove(path);
  }
}

// Replaces `path` with a symbolic link to `target`.
void PlantSymlink(const std::string& target, const std::string& path) {
  fs::remove(path);
  ASSERT_EQ(::symlink(target.c_str(), path.c_str()), 0) << std::strerror(errno);
}

TEST(SessionStoreTest, SymlinksPlantedInASessionAreRefused) {
  TempDir tmp;
  {
    const std::string dir = MakeThreeShotSession(tmp, "journal");
    const std::string outside = tmp.Sub("outside.jsonl");
    const std::string journal = ReadText(dir + "/journal.jsonl");
    WriteText(outside, journal);
    PlantSymlink(outside, dir + "/journal.jsonl");
    SessionSnapshot snap = VerifySession(dir);
    EXPECT_TRUE(HasProblem(snap, SessionProblemKind::kBadJournal, "journal.jsonl"));
    auto store = SessionStore::Open(dir, {});
    ASSERT_FALSE(store.ok());
    EXPECT_TRUE(Contains(store.status().message(), "journal.jsonl")) << store.status().message();
    EXPECT_TRUE(Contains(store.status().message(), "symbolic link")) << store.status().message();
    EXPECT_EQ(ReadText(outside), journal);
  }
  {
    // Create neither truncates nor appends to a planted journal link.
    const std::string dir = tmp.Sub("fresh");
    fs::create_directories(dir);
    const std::string outside = tmp.Sub("outside_empty.jsonl");
    WriteText(outside, "");
    PlantSymlink(outside, dir + "/journal.jsonl");
    auto store = SessionStore::Create(dir, TestHeader(), {});
    ASSERT_FALSE(store.ok());
    EXPECT_TRUE(Contains(store.status().message(), "journal.jsonl")) << store.status().message();
    EXPECT_TRUE(Contains(store.status().message(), "symbolic link")) << store.status().message();
    EXPECT_EQ(ReadText(outside), "");
  }
  {
    const std::string dir = MakeThreeShotSession(tmp, "lock");
    const std::string outside = tmp.Sub("outside.lock");
    WriteText(outside, "keep me\n");
    PlantSymlink(outside, dir + "/.lock");
    auto store = SessionStore::Open(dir, {});
    ASSERT_FALSE(store.ok());
    EXPECT_TRUE(Contains(store.status().message(), ".lock")) << store.status().message();
    EXPECT_TRUE(Contains(store.status().message(), "symbolic link")) << store.status().message();
    EXPECT_EQ(ReadText(outside), "keep me\n");
  }
  {
    const std::string dir = MakeThreeShotSession(tmp, "manifest");
    const std::string outside = tmp.Sub("outside.json");
    WriteText(outside, "keep me\n");
    auto store = MustOpen(dir);
    ASSERT_TRUE(store);
    PlantSymlink(outside, dir + "/session.json.tmp");
    Status checkpoint = store->Checkpoint();
    EXPECT_FALSE(checkpoint.ok());
    EXPECT_TRUE(Contains(checkpoint.message(), "session.json.tmp")) << checkpoint.message();
    EXPECT_TRUE(Contains(checkpoint.message(), "symbolic link")) << checkpoint.message();
    EXPECT_EQ(ReadText(outside), "keep me\n");
    EXPECT_FALSE(fs::is_symlink(dir + "/session.json"));
    // A shot's temp file likewise.
    PlantSymlink(outside, dir + "/shots/0004.jpg.tmp");
    Status added = store->AddShot(TestShot(4));
    EXPECT_FALSE(added.ok());
    EXPECT_TRUE(Contains(added.message(), "0004.jpg.tmp")) << added.message();
    EXPECT_EQ(ReadText(outside), "keep me\n");
    ASSERT_TRUE(store->Close().ok());
    EXPECT_EQ(ReadText(outside), "keep me\n");
  }
  {
    const std::string dir = MakeThreeShotSession(tmp, "shotsdir");
    const std::string outside = tmp.Sub("outside_shots");
    fs::rename(dir + "/shots", outside);
    PlantSymlink(outside, dir + "/shots");
    auto store = SessionStore::Open(dir, {});
    ASSERT_FALSE(store.ok());
    EXPECT_TRUE(Contains(store.status().message(), "shots")) << store.status().message();
    EXPECT_TRUE(Contains(store.status().message(), "symbolic link")) << store.status().message();
    EXPECT_EQ(std::distance(fs::directory_iterator(outside), fs::directory_iterator()), 3);
  }
}

}  // namespace
}  // namespace viewsphere
