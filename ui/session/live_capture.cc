#include "ui/session/live_capture.h"

#include <cstdio>
#include <map>
#include <memory>

#include "guidance/shot_worker.h"

namespace viewsphere {
namespace {

bool AtHint(const LiveView& view, const LiveCaptureOptions& options) {
  return DecideAutoShoot(view.pose ? &*view.pose : nullptr, view.has_frame ? &view.frame : nullptr, view.hint,
                         options.auto_shoot)
      .shoot;
}

}  // namespace

std::string DescribeLive(const LiveView& view, const HintOptions& options) {
  if (!view.pose) return "live: no model to localize against yet";
  const LivePose& pose = *view.pose;
  if (!pose.localized) return "live: not localized (" + pose.message + ")";
  std::string line = "live:";
  if (view.has_frame) {
    const SphericalPose here = view.frame.CameraSpherical(pose.cam_from_world);
    char text[160];
    std::snprintf(text, sizeof(text), " azimuth %.0f°, elevation %.0f°, %.1f radii", here.azimuth_deg,
                  here.elevation_deg, here.distance);
    line += text;
    if (view.hint.has_target) line += "; to the hint: " + DescribeMove(here, view.hint.target, options);
  }
  return line + (pose.would_register ? "; a shot now would register" : "; a shot now would NOT register: " + pose.message);
}

LiveCaptureResult RunLiveCapture(const LiveCaptureOptions& run, const SourceRegistry& registry,
                                 const LiveCaptureHooks& hooks) {
  SessionLoop session(run.record.session_dir, run.session);
  std::unique_ptr<ShotWorker> worker;
  std::map<int, ShotRecord> submitted;  // shot id -> record, for the worker's completions
  // Live pose: the index is rebuilt on the worker thread after each shot and
  // read by the recording thread for every preview frame (LiveLocalizer is
  // made for exactly these two threads).
  LiveLocalizer localizer;
  LiveView live;
  // Guidance has nothing left to hint (from the worker's last completion; the
  // loop itself belongs to the worker thread while it runs).
  bool finished = false;
  const auto live_period = std::chrono::milliseconds(200);  // 5 Hz

  auto apply_completions = [&](SessionStore* store) -> Status {
    if (!worker) return Status::Ok();
    for (ShotWorker::Completion& done : worker->Poll()) {
      VS_RETURN_IF_ERROR(session.Record(store, submitted.at(done.shot_id), done.outcome, done.after));
      finished = done.after.finished;
      submitted.erase(done.shot_id);
      if (done.outcome.ok()) {
        live.hint = done.outcome->next_hint;
        live.has_frame = done.outcome->has_frame;
        live.frame = done.outcome->frame;
      }
      if (hooks.on_outcome)
        for (const ShotRecord& shot : store->shots())
          if (shot.id == done.shot_id) hooks.on_outcome(shot, done.outcome, done.after);
    }
    return Status::Ok();
  };
  auto start_worker = [&] {
    worker = std::make_unique<ShotWorker>(session.loop(), [&localizer](const CaptureLoop& loop, const ShotWorker::Completion&) {
      if (loop.sfm().HasModel()) (void)localizer.Update(loop.sfm());
    });
  };
  auto remove_shot = [&](SessionStore* store, int id) -> Status {
    // The shots still in the SfM first: their completions would be recorded over the removal, and the
    // worker holds the loop the removal replaces.
    if (worker) {
      worker->Drain();
      VS_RETURN_IF_ERROR(apply_completions(store));
      worker.reset();
    }
    // A refusal (no such shot, removed already) changes nothing and the capture goes on.
    const StatusOr<int> chosen = session.ShotToRemove(*store, id);
    const StatusOr<ShotRemoval> removal =
        chosen.ok() ? session.RemoveShot(store, *chosen) : StatusOr<ShotRemoval>(chosen.status());
    // The removal is on disk but the engine failed: the capture ends with the error (resume rebuilds).
    if (chosen.ok() && !removal.ok()) return removal.status();
    if (removal.ok()) {
      const CaptureLoop& loop = *session.loop();
      finished = loop.Finished();
      live.hint = loop.hint();
      live.has_frame = loop.report().has_frame;
      live.frame = loop.report().frame;
      live.pose.reset();  // localized against the model that is gone
      if (loop.sfm().HasModel())
        (void)localizer.Update(loop.sfm());
      else
        localizer.Clear();
      if (hooks.info) hooks.info(removal->message);
    } else if (hooks.warning) {
      hooks.warning("cannot remove: " + removal.status().message());
    }
    if (hooks.on_removed) hooks.on_removed(removal, store->shots(), session.loop()->Snapshot());
    if (!run.synchronous) start_worker();
    return Status::Ok();
  };

  RecordEvents events;
  events.info = hooks.info;
  events.warning = hooks.warning;
  events.stop_requested = [&] {
    if (hooks.stop_requested && hooks.stop_requested()) return true;
    // A live session ends when guidance has nothing left to hint.
    return !run.synchronous && session.started() && finished && (!worker || worker->Pending() == 0);
  };
  if (run.record.keys) events.poll_key = hooks.poll_key;
  if (!run.skip_sources.empty())
    events.shot_due = [&run](const Frame& frame) { return run.skip_sources.count(frame.source_name) == 0; };
  if (!run.synchronous) {
    events.on_frame = [&](const Frame& frame) {
      const auto now = std::chrono::steady_clock::now();
      if (localizer.HasIndex() && now - live.localized_at >= live_period) {
        StatusOr<LivePose> pose = localizer.Localize(frame.image);
        live.localized_at = now;
        if (pose.ok()) live.pose = *pose;
      }
      if (hooks.on_preview) hooks.on_preview(frame, live);
    };
  }
  if (run.auto_trigger) {
    events.shot_due = [&](const Frame&) {
      const auto now = std::chrono::steady_clock::now();
      // Until a model exists there is nothing to localize against: shoot on the interval.
      const bool no_model = !localizer.HasIndex();
      const double interval = run.record.interval_s > 0 ? run.record.interval_s : 1.0;
      const bool due = (no_model && now - live.shot_at >= std::chrono::duration<double>(interval)) ||
                       (!no_model && worker && worker->Pending() == 0 && AtHint(live, run) &&
                        now - live.shot_at >= std::chrono::seconds(1));
      if (due) live.shot_at = now;
      return due;
    };
  }
  events.on_store = [&](SessionStore* store, const ShotRecord* saved, bool final) -> Status {
    if (!session.started()) {
      VS_RETURN_IF_ERROR(session.Start(store->header()));
      if (run.catch_up) VS_RETURN_IF_ERROR(session.CatchUp(store));
      finished = session.loop()->Finished();  // no worker yet: the loop is this thread's
      live.hint = session.loop()->hint();
      if (!run.synchronous) start_worker();
    }
    if (saved == nullptr && !final && hooks.poll_removal)
      if (const std::optional<int> request = hooks.poll_removal()) VS_RETURN_IF_ERROR(remove_shot(store, *request));
    if (saved != nullptr) {
      if (hooks.on_saved) hooks.on_saved(*saved);
      if (run.synchronous) {
        VS_RETURN_IF_ERROR(session.Process(store, *saved));
      } else {
        submitted[saved->id] = *saved;
        worker->Submit(saved->id, session.PathOf(*saved), session.NameOf(*saved));
      }
    }
    if (final && worker) worker->Drain();
    VS_RETURN_IF_ERROR(apply_completions(store));
    if (final) return session.Finish(store);
    return Status::Ok();
  };

  LiveCaptureResult result;
  result.summary = RecordShots(run.record, registry, events);
  result.started = session.started();
  return result;
}

}  // namespace viewsphere
