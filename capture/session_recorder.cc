#include "capture/session_recorder.h"

#include <cmath>
#include <cstdio>
#include <memory>

#include "capture/session_store.h"

namespace viewsphere {

namespace {

std::string Fixed(double value, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, value);
  return buf;
}

std::string Describe(const CameraIntrinsics& k) {
  return k.model + " " + k.ParamsString() + " for " + std::to_string(k.width) + "x" + std::to_string(k.height) +
         " (" + k.source + ")";
}

bool SameIntrinsics(const CameraIntrinsics& a, const CameraIntrinsics& b) {
  if (a.model != b.model || a.params.size() != b.params.size()) return false;
  if (!a.Check().ok() || !b.Check().ok()) return false;  // Scaled() needs valid ones
  CameraIntrinsics scaled = b.width == a.width && b.height == a.height ? b : b.Scaled(a.width, a.height);
  for (size_t i = 0; i < a.params.size(); ++i)
    if (std::abs(a.params[i] - scaled.params[i]) > 1e-6 * std::max(1.0, std::abs(a.params[i]))) return false;
  return true;
}

int64_t SteadyNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

// Per-frame errors a stream survives: the next Next() goes on with the next frame.
bool RecoverableFrameError(const Status& status) {
  return status.code() == StatusCode::kCorrupt || status.code() == StatusCode::kInvalidArgument ||
         status.code() == StatusCode::kIoError;
}

}  // namespace

Status RecordOptions::Check() const {
  const auto bad = [](const std::string& message) { return Status(StatusCode::kInvalidArgument, message); };
  if (camera_uri.empty()) return bad("--camera is required, e.g. --camera aravis:Fake_1 or --camera folder:DIR");
  if (session_dir.empty()) return bad("--session is required: the folder the shots are saved in");
  if (count < 0) return bad("--count must be >= 0 (0 = until the stream ends), got " + std::to_string(count));
  if (!(interval_s < 0 || std::isfinite(interval_s)))
    return bad("--interval must be a number of seconds >= 0");
  if (jpeg_quality < 1 || jpeg_quality > 100)
    return bad("--jpeg-quality must be in 1..100, got " + std::to_string(jpeg_quality));
  if (width < 0 || height < 0) return bad("--width and --height must be >= 0 (0 = camera default)");
  if (!(frame_rate >= 0) || !std::isfinite(frame_rate)) return bad("--fps must be >= 0 (0 = camera default)");
  if (!pixel_format.empty() && !ParsePixelFormat(pixel_format))
    return bad("--pixel-format '" + pixel_format + "' is unknown; use e.g. Mono8, RGB8, BGR8, YUYV, MJPEG, BayerRG8");
  if (!(lens_focal_length_mm >= 0) || !std::isfinite(lens_focal_length_mm))
    return bad("--lens-focal-mm must be >= 0 (0 = unknown)");
  if (!(frame_timeout_s > 0)) return bad("frame timeout must be positive");
  if (checkpoint_every < 1) return bad("checkpoint interval must be >= 1 shot");
  if (!camera_params.empty() && !calibration_file.empty())
    return bad("give either --camera-params or --calibration, not both");
  return quality.Check();
}

nlohmann::json RecordOptions::ToJson() const {
  return {{"camera", camera_uri},
          {"count", count},
          {"interval_s", interval_s},
          {"camera_params", camera_params},
          {"calibration", calibration_file},
          {"lens_focal_mm", lens_focal_length_mm},
          {"width", width},
          {"height", height},
          {"pixel_format", pixel_format},
          {"fps", frame_rate},
          {"lock_controls", lock_controls},
          {"jpeg_quality", jpeg_quality},
          {"keys", keys},
          {"app", app_options},
          {"check_motion", check_motion ? nlohmann::json(*check_motion) : nlohmann::json("auto")},
          {"quality",
           {{"analysis_width", quality.analysis_width},
            {"history", quality.history},
            {"min_history", quality.min_history},
            {"min_relative_sharpness", quality.min_relative_sharpness},
            {"max_clipped_high", quality.max_clipped_high},
            {"max_clipped_low", quality.max_clipped_low},
            {"max_motion_px", quality.max_motion_px}}}};
}

StatusOr<std::optional<CameraIntrinsics>> ResolveIntrinsics(const RecordOptions& options, const SourceInfo& info,
                                                            const std::optional<ExifInfo>& frame_exif, int width,
                                                            int height, std::string* note) {
  if (!options.camera_params.empty()) {
    StatusOr<CameraIntrinsics> k = ParseCameraParams(options.camera_params, width, height);
    if (!k.ok()) return k.status();
    *note = "intrinsics from --camera-params: " + Describe(*k);
    return std::optional<CameraIntrinsics>(*k);
  }
  if (!options.calibration_file.empty()) {
    StatusOr<Calibration> calibration = LoadCalibration(options.calibration_file);
    if (!calibration.ok()) return calibration.status();
    CameraIntrinsics k = calibration->intrinsics;
    if (k.width != width || k.height != height) {
      // Same aspect ratio: a binned or resized stream of the calibrated sensor.
      if (std::abs(static_cast<double>(k.width) * height - static_cast<double>(k.height) * width) >
          0.01 * static_cast<double>(k.width) * height)
        return Status(StatusCode::kInvalidArgument,
                      "calibration " + options.calibration_file + " is for " + std::to_string(k.width) + "x" +
                          std::to_string(k.height) + " images but " + info.uri + " delivers " +
                          std::to_string(width) + "x" + std::to_string(height) +
                          "; calibrate at this size or request it with --width/--height");
      k = k.Scaled(width, height);
    }
    k.source = "calibration";
    *note = "intrinsics from " + options.calibration_file + ": " + Describe(k);
    return std::optional<CameraIntrinsics>(k);
  }
  if (info.pixel_pitch_um > 0 && options.lens_focal_length_mm > 0) {
    CameraIntrinsics k = IntrinsicsFromPixelPitch(options.lens_focal_length_mm, info.pixel_pitch_um, width, height);
    *note = "intrinsics from the " + Fixed(info.pixel_pitch_um, 2) + " um pixel pitch and a " +
            Fixed(options.lens_focal_length_mm, 1) + " mm lens: " + Describe(k);
    return std::optional<CameraIntrinsics>(k);
  }
  std::string pitch_hint;
  if (info.pixel_pitch_um > 0)
    pitch_hint = " (the camera reports a " + Fixed(info.pixel_pitch_um, 2) +
                 " um pixel pitch: give --lens-focal-mm to use it)";
  if (frame_exif) {
    if (std::optional<CameraIntrinsics> k = IntrinsicsFromExif(*frame_exif, width, height)) {
      *note = "intrinsics from the replayed file's EXIF: " + Describe(*k) + pitch_hint;
      return std::optional<CameraIntrinsics>(*k);
    }
  }
  *note = "no intrinsics: COLMAP will guess the focal length; give --camera-params or calibrate" + pitch_hint;
  return std::optional<CameraIntrinsics>();
}

RecordSummary RecordShots(const RecordOptions& options, const SourceRegistry& registry, const RecordEvents& events) {
  RecordSummary summary;
  summary.session_dir = options.session_dir;
  const auto info = [&events](const std::string& line) {
    if (events.info) events.info(line);
  };
  const auto warn = [&events](const std::string& line) {
    if (events.warning) events.warning(line);
  };
  const auto fail = [&summary](const Status& status) {
    summary.status = status;
    return summary;
  };
  // An unreadable replayed file: warned about and listed up to
  // kMaxBadInputMessages, counted always (a looping replay repeats them).
  const auto note_bad_input = [&summary, &warn](const std::string& warning, const std::string& message) {
    ++summary.bad_input_count;
    if (summary.bad_input_count <= kMaxBadInputMessages) {
      warn("viewsphere: " + warning);
      summary.bad_inputs.push_back(message);
    }
    if (summary.bad_input_count == kMaxBadInputMessages + 1)
      warn("viewsphere: more than " + std::to_string(kMaxBadInputMessages) +
           " unreadable input files; further ones are counted, not listed");
  };

  if (Status check = options.Check(); !check.ok()) return fail(check);
  if (options.keys && !events.poll_key)
    return fail(Status(StatusCode::kInvalidArgument, "--keys needs a terminal to read keys from"));
  // Bad intrinsics inputs fail before any camera or disk work.
  if (!options.camera_params.empty()) {
    StatusOr<CameraIntrinsics> k = ParseCameraParams(options.camera_params, 0, 0);
    if (!k.ok()) return fail(k.status());
  }
  if (!options.calibration_file.empty()) {
    StatusOr<Calibration> calibration = LoadCalibration(options.calibration_file);
    if (!calibration.ok()) return fail(calibration.status());
  }

  SessionStoreOptions store_options;
  store_options.jpeg_quality = options.jpeg_quality;
  store_options.checkpoint_every = options.checkpoint_every;
  std::unique_ptr<SessionStore> store;
  if (SessionStore::Exists(options.session_dir)) {
    // Open first: a busy or damaged session fails before the camera starts.
    auto opened = SessionStore::Open(options.session_dir, store_options);
    if (!opened.ok()) return fail(opened.status());
    store = std::move(*opened);
    summary.resumed = true;
    for (const std::string& note : store->recovery_notes()) info("session: " + note);
    info("continuing session " + options.session_dir + ": " + std::to_string(store->shots().size()) +
         " shots, the next is " + ShotFileName(store->next_shot_id()));
    if (store->header().camera.uri != options.camera_uri)
      warn("warning: session " + options.session_dir + " was recorded with camera " + store->header().camera.uri +
           ", now recording with " + options.camera_uri + "; the new shots may have other intrinsics");
  }
  const int existing_shots = store ? static_cast<int>(store->shots().size()) : 0;

  StatusOr<std::unique_ptr<FrameSource>> created = registry.Create(options.camera_uri);
  if (!created.ok()) return fail(created.status());
  std::unique_ptr<FrameSource> source = std::move(*created);
  const std::string scheme = options.camera_uri.substr(0, options.camera_uri.find(':'));
  const Backend* backend = registry.Find(scheme);
  const bool replay = backend && (backend->capabilities & kCapReplay);

  if (Status opened = source->Open(); !opened.ok()) return fail(opened);
  StreamConfig config;
  config.width = options.width;
  config.height = options.height;
  if (!options.pixel_format.empty()) config.pixel_format = *ParsePixelFormat(options.pixel_format);
  config.frame_rate = options.frame_rate;
  std::string config_message;
  ConfigStatus config_status = source->Configure(&config, &config_message);
  if (config_status == ConfigStatus::kInvalid) {
    source->Close();
    return fail(Status(StatusCode::kInvalidArgument,
                       options.camera_uri + " cannot deliver the requested stream: " + config_message +
                           "; change --width/--height/--pixel-format/--fps"));
  }
  if (config_status == ConfigStatus::kAdjusted)
    warn("camera adjusted the request: " + config_message + " (now " + std::to_string(config.width) + "x" +
         std::to_string(config.height) + " " + PixelFormatName(config.pixel_format) + " at " +
         Fixed(config.frame_rate, 1) + " fps)");
  if (Status started = source->Start(); !started.ok()) {
    source->Close();
    return fail(started);
  }

  const double interval_s = options.interval_s >= 0 ? options.interval_s : (replay ? 0.0 : 1.0);
  const int target_total = options.count > 0 ? existing_shots + options.count : 0;
  QualityGateOptions gate_options = options.quality;
  // Motion is still measured and recorded; only its verdict is switched off.
  if (!options.check_motion.value_or(scheme != "folder")) gate_options.max_motion_px = 1e12;
  QualityGate gate(gate_options);
  bool due = !options.keys;  // a shot is wanted now
  bool first_frame = true;
  std::optional<int64_t> last_shot_ns;
  std::string last_rejection;
  int64_t last_frame_ns = SteadyNowNs();
  Status end_status;

  for (;;) {
    if (store && events.on_store) {
      end_status = events.on_store(store.get(), nullptr, false);
      if (!end_status.ok()) break;
    }
    if (events.stop_requested && events.stop_requested()) {
      summary.interrupted = true;
      break;
    }
    if (options.keys) {
      RecordKey key = events.poll_key();
      if (key == RecordKey::kQuit) {
        summary.interrupted = true;
        break;
      }
      if (key == RecordKey::kShoot) due = true;
    }
    Frame frame;
    Status next = source->Next(&frame, std::chrono::milliseconds(100));
    if (next.code() == StatusCode::kTimeout) {
      if (!replay && static_cast<double>(SteadyNowNs() - last_frame_ns) > options.frame_timeout_s * 1e9) {
        end_status = Status(StatusCode::kTimeout, "no frame from " + options.camera_uri + " for " +
                                                      Fixed(options.frame_timeout_s, 1) +
                                                      " s; check the camera's connection and trigger settings");
        break;
      }
      continue;
    }
    if (next.code() == StatusCode::kEndOfStream) break;
    if (!next.ok()) {
      if (source->state() == SourceState::kStreaming && RecoverableFrameError(next)) {
        if (replay) {
          note_bad_input(EscapeNonUtf8(next.ToString()), EscapeNonUtf8(next.message()));
        } else {
          warn("viewsphere: " + EscapeNonUtf8(next.ToString()));
        }
        continue;
      }
      end_status = next;
      break;
    }
    last_frame_ns = SteadyNowNs();
    ++summary.frames_seen;
    if (events.on_frame) events.on_frame(frame);
    // Names of replayed files may be any bytes: messages show them escaped.
    const std::string label =
        !frame.source_name.empty() ? EscapeNonUtf8(frame.source_name) : "#" + std::to_string(frame.sequence);

    if (first_frame) {
      first_frame = false;
      // After the first frame, so auto exposure had a moment to settle.
      std::map<std::string, ControlValue> locked;
      if (options.lock_controls) {
        Status lock = source->LockControls(
            {ControlId::kExposureUs, ControlId::kGainDb, ControlId::kFocus, ControlId::kWhiteBalanceK});
        if (!lock.ok())
          warn("warning: could not lock the camera controls (" + lock.ToString() +
               "); exposure and focus may drift between shots");
        std::string list;
        for (const auto& [id, value] : source->locked_controls()) {
          locked[ControlName(id)] = value;
          list += (list.empty() ? "" : ", ") + std::string(ControlName(id)) + "=" + ControlValueToString(value);
        }
        if (!list.empty()) info("locked " + list);
      }
      std::string note;
      SourceInfo source_info = source->Info();
      if (source_info.uri.empty()) source_info.uri = options.camera_uri;
      StatusOr<std::optional<CameraIntrinsics>> resolved =
          ResolveIntrinsics(options, source_info, frame.exif, frame.image.cols, frame.image.rows, &note);
      if (!resolved.ok()) {
        end_status = resolved.status();
        break;
      }
      if (!store) {
        SessionHeader header;
        header.camera.uri = options.camera_uri;
        header.camera.backend = source_info.backend.empty() ? scheme : source_info.backend;
        header.camera.model = source_info.model;
        header.camera.serial = source_info.serial;
        header.camera.pixel_pitch_um = source_info.pixel_pitch_um;
        header.intrinsics = *resolved;
        header.locked_controls = locked;
        header.options = options.ToJson();
        auto made = SessionStore::Create(options.session_dir, header, store_options);
        if (!made.ok()) {
          end_status = made.status();
          break;
        }
        store = std::move(*made);
        info("new session " + options.session_dir);
        info(note);
      } else if (!store->header().intrinsics && resolved->has_value()) {
        SessionHeader header = store->header();
        header.intrinsics = *resolved;
        if (Status set = store->SetHeader(header); !set.ok()) {
          end_status = set;
          break;
        }
        info(note);
        warn("warning: the session's earlier " + std::to_string(existing_shots) +
             " shots were saved without these intrinsics");
      } else if (store->header().intrinsics) {
        const CameraIntrinsics& kept = *store->header().intrinsics;
        if (resolved->has_value() && (*resolved)->source != "exif" && !SameIntrinsics(kept, **resolved))
          warn("warning: keeping the session's intrinsics " + Describe(kept) + "; ignoring " + Describe(**resolved));
        info("intrinsics of the session: " + Describe(kept));
      } else {
        info(note);
      }
      summary.intrinsics = store->header().intrinsics;
    }

    const QualityReport report = gate.Evaluate(frame.image);
    const int64_t clock_ns = replay ? frame.timestamp_ns : SteadyNowNs();
    // A key pressed while this frame was awaited is for this frame, not the next
    // one (a frame interval less from key to shot).
    if (options.keys) {
      const RecordKey key = events.poll_key();
      if (key == RecordKey::kQuit) {
        summary.interrupted = true;
        break;
      }
      if (key == RecordKey::kShoot) due = true;
    }
    if (!options.keys && events.shot_due)
      due = events.shot_due(frame);
    else if (!options.keys)
      // 0.1 ms of slack: 10 fps frames are due every 0.3 s despite rounding.
      due = interval_s <= 0 || !last_shot_ns ||
            static_cast<double>(clock_ns - *last_shot_ns) >= interval_s * 1e9 - 1e5;
    if (!due) continue;
    if (!report.accepted()) {
      ++summary.frames_rejected;
      ++summary.rejected_by_verdict[QualityVerdictName(report.verdict)];
      // A live camera repeats a rejection many times a second: say it once
      // per kind until a shot is saved.
      const std::string verdict = QualityVerdictName(report.verdict);
      if (replay || verdict != last_rejection) info("frame " + label + " rejected: " + report.reason);
      last_rejection = verdict;
      continue;
    }
    last_rejection.clear();
    if (!IsValidUtf8(frame.source_name)) {
      // The session's JSON files hold only UTF-8 (the store refuses the
      // name): the file is skipped like an unreadable one and the rest recorded.
      const std::string message = "replayed file '" + label +
                                  "' was skipped: its name is not valid UTF-8 (\\xNN marks the bytes that are not), "
                                  "and the session's JSON files hold only UTF-8 text; rename it to a UTF-8 name (e.g. "
                                  "with convmv) and continue the session to add it";
      if (replay) {
        note_bad_input(message, message);
      } else {
        warn("viewsphere: " + message);
      }
      continue;
    }

    ShotInput shot;
    shot.image = frame.image;
    shot.timestamp_ns = frame.timestamp_ns;
    shot.source_name = frame.source_name;
    shot.source_exif = frame.exif;
    if (frame.exif && frame.exif->subject_distance_m) shot.subject_distance_m = frame.exif->subject_distance_m;
    shot.quality.verdict = QualityVerdictName(report.verdict);
    shot.quality.sharpness = report.sharpness;
    shot.quality.relative_sharpness = report.relative_sharpness;
    shot.quality.clipped_high = report.clipped_high;
    shot.quality.clipped_low = report.clipped_low;
    shot.quality.motion_px = report.motion_px;
    ShotRecord saved;
    if (Status added = store->AddShot(shot, &saved); !added.ok()) {
      end_status = added;
      break;
    }
    ++summary.shots_saved;
    summary.last_shot_file = saved.file;
    last_shot_ns = clock_ns;
    if (options.keys) due = false;
    info("shot " + std::to_string(saved.id) + (target_total > 0 ? "/" + std::to_string(target_total) : "") +
         " saved " + saved.file + (frame.source_name.empty() ? "" : " from " + label) + " (sharpness " +
         Fixed(report.relative_sharpness, 2) + ")");
    if (events.on_store) {
      end_status = events.on_store(store.get(), &saved, false);
      if (!end_status.ok()) break;
    }
    if (options.count > 0 && summary.shots_saved >= options.count) break;
  }

  (void)source->Stop();
  source->Close();
  if (store && events.on_store) {
    Status final_status = events.on_store(store.get(), nullptr, true);
    if (end_status.ok()) end_status = final_status;
  }
  if (store) {
    summary.session_shots = static_cast<int>(store->shots().size());
    summary.intrinsics = store->header().intrinsics;
    Status closed = store->Close();
    if (!closed.ok() && end_status.ok()) end_status = closed;
  }
  if (end_status.ok() && summary.bad_input_count > 0) {
    end_status = Status(StatusCode::kCorrupt, std::to_string(summary.bad_input_count) + " input file" +
                                                  (summary.bad_input_count == 1 ? "" : "s") +
                                                  " could not be read and were skipped (see above); every other "
                                                  "frame was recorded");
  }
  if (end_status.ok() && summary.frames_seen == 0 && !summary.interrupted)
    end_status = Status(StatusCode::kNotFound, options.camera_uri + " delivered no frames; nothing was recorded");
  summary.status = end_status;
  return summary;
}

}  // namespace viewsphere
