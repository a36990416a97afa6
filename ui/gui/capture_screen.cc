#include "ui/gui/capture_screen.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "ui/gui/figures.h"
#include "ui/gui/widgets.h"

namespace viewsphere {
namespace {

constexpr double kPi = 3.14159265358979323846;

ImU32 Rgb(const Eigen::Vector3i& c, int alpha = 255) { return IM_COL32(c.x(), c.y(), c.z(), alpha); }
double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const double c = a.normalized().dot(b.normalized());
  return std::acos(std::clamp(c, -1.0, 1.0)) * 180.0 / kPi;
}

}  // namespace

cv::Mat LoadShotThumbnail(const std::string& session_dir, const ShotRecord& shot) {
  const cv::Mat image = cv::imread(session_dir + "/" + shot.file, cv::IMREAD_COLOR);
  cv::Mat small;
  if (!image.empty())
    cv::resize(image, small, cv::Size(160, 160 * image.rows / std::max(1, image.cols)), 0, 0, cv::INTER_AREA);
  return small;
}

std::string ShotOutcomeLine(const ShotRecord& shot) {
  return "shot " + std::to_string(shot.id) + " " + ShotStatusName(shot.status) +
         (shot.reason.empty() ? "" : ": " + shot.reason);
}

Eigen::Vector3i ArrowColor() { return Eigen::Vector3i(255, 40, 200); }
Eigen::Vector3i WouldRegisterColor() { return Eigen::Vector3i(40, 160, 60); }
Eigen::Vector3i WouldNotRegisterColor() { return Eigen::Vector3i(200, 40, 40); }
Eigen::Vector3i FeedbackColor() { return Eigen::Vector3i(255, 200, 60); }
Eigen::Vector3i StatusColor(ShotStatus status) {
  switch (status) {
    case ShotStatus::kRegistered: return Eigen::Vector3i(40, 170, 70);
    case ShotStatus::kRejected: return Eigen::Vector3i(230, 140, 20);
    case ShotStatus::kFailed: return Eigen::Vector3i(210, 40, 40);
    case ShotStatus::kRemoved: return Eigen::Vector3i(60, 60, 90);  // dark slate: out of the model, file kept
    case ShotStatus::kCaptured: break;
  }
  return Eigen::Vector3i(140, 140, 140);
}

Eigen::Vector3i ModelViewCameraColor() { return Eigen::Vector3i(60, 200, 90); }
Eigen::Vector3i ModelViewLiveColor() { return Eigen::Vector3i(40, 120, 255); }

CaptureModelView ModelViewOf(const SparseModel& model, size_t max_points) {
  CaptureModelView view;
  const size_t n = model.points3D.size();
  const size_t stride = max_points > 0 && n > max_points ? (n + max_points - 1) / max_points : 1;
  view.points.reserve(n / stride + 1);
  view.colors.reserve(n / stride + 1);
  size_t i = 0;
  for (const auto& [id, point] : model.points3D) {
    if (i++ % stride != 0) continue;
    view.points.push_back(point.xyz);
    view.colors.push_back(Eigen::Vector3f(static_cast<float>(point.rgb[0]), static_cast<float>(point.rgb[1]),
                                          static_cast<float>(point.rgb[2])) / 255.0f);
  }
  const Eigen::Vector3i c = ModelViewCameraColor();
  for (const auto& [id, image] : model.images) {
    FigureCamera camera;
    camera.cam_from_world = image.cam_from_world;
    auto intrinsics = model.cameras.find(image.camera_id);
    if (intrinsics != model.cameras.end() && intrinsics->second.intrinsics.height > 0) {
      const CameraIntrinsics& k = intrinsics->second.intrinsics;
      camera.width_over_height = static_cast<double>(k.width) / k.height;
      camera.focal_over_height = k.fy() / k.height;
    }
    camera.color = c.cast<float>() / 255.0f;
    view.cameras.push_back(camera);
  }
  return view;
}

Status HintArrowOptions::Check() const {
  if (!(full_length_deg > 0.0 && full_length_deg <= 180.0))
    return Status(StatusCode::kInvalidArgument, "hint arrow full_length_deg must be in (0, 180]");
  if (!(min_length_fraction > 0.0 && min_length_fraction <= 1.0))
    return Status(StatusCode::kInvalidArgument, "hint arrow min_length_fraction must be in (0, 1]");
  if (!(at_target_deg >= 0.0) || !(at_target_distance_ratio >= 0.0))
    return Status(StatusCode::kInvalidArgument, "hint arrow at-target tolerances must be >= 0");
  return Status::Ok();
}

HintArrow ComputeHintArrow(const Rigid3d& live_cam_from_world, const ObjectFrame& frame, const Hint& hint,
                           const HintOptions& hint_options, const HintArrowOptions& options) {
  HintArrow arrow;
  if (!hint.has_target) return arrow;
  const Eigen::Vector3d here = CameraCenter(live_cam_from_world);
  const SphericalPose from = frame.Spherical(here);
  arrow.valid = true;
  arrow.words = DescribeMove(from, hint.target, hint_options);
  arrow.angle_to_target_deg = AngleDeg(DirectionOf(from), DirectionOf(hint.target));
  const double distance_ratio =
      from.distance > 0.0 ? std::abs(hint.target.distance / from.distance - 1.0) : std::numeric_limits<double>::infinity();
  arrow.at_target =
      arrow.angle_to_target_deg <= options.at_target_deg && distance_ratio <= options.at_target_distance_ratio;
  // The way to go, seen by the camera: x right, y down in its image.
  const Eigen::Vector3d move_cam = live_cam_from_world.rotation * (hint.target_center_sfm - here);
  const Eigen::Vector2d in_image(move_cam.x(), move_cam.y());
  if (in_image.norm() > 1e-12 * std::max(1.0, move_cam.norm())) arrow.direction = in_image.normalized();
  arrow.length_fraction =
      std::clamp(arrow.angle_to_target_deg / options.full_length_deg, options.min_length_fraction, 1.0);
  return arrow;
}

CaptureScreen::CaptureScreen(ImGuiLayer* layer, SceneRenderer* renderer) : layer_(layer), renderer_(renderer) {
  VS_CHECK(layer_ != nullptr && renderer_ != nullptr);
}

bool CaptureScreen::ModelViewKey::operator==(const ModelViewKey& other) const {
  return model == other.model && revision == other.revision && live == other.live &&
         (!live || (live_cam_from_world.rotation.coeffs() == other.live_cam_from_world.rotation.coeffs() &&
                    live_cam_from_world.translation == other.live_cam_from_world.translation)) &&
         center == other.center && axes == other.axes && width == other.width && height == other.height;
}

// The model seen from a fixed oblique side of the object frame (azimuth -60°,
// elevation 35°: the first shot's side, a little ahead of it), far enough to
// hold the ring of registered cameras. Fixed rather than turning, so the live
// frustum is seen moving around the object, and so the view is redrawn only
// when the model or the live pose changed (a few times a second at most),
// not every frame.
StatusOr<cv::Mat> CaptureScreen::ModelViewImage(const CaptureScreenData& data, int width, int height) {
  const bool live = data.live && data.live->localized;
  ModelViewKey key;
  key.model = data.model.get();
  key.revision = data.model_revision;
  key.live = live;
  if (live) key.live_cam_from_world = data.live->cam_from_world;
  key.center = data.frame.center;
  key.axes = data.frame.sfm_from_object;
  key.width = width;
  key.height = height;
  if (model_view_key_ && *model_view_key_ == key && !model_view_image_.empty()) return model_view_image_;

  const CaptureModelView& model = *data.model;
  std::vector<double> distances;
  for (const FigureCamera& camera : model.cameras)
    distances.push_back((CameraCenter(camera.cam_from_world) - data.frame.center).norm());
  const double ring = distances.empty() ? 4.0 * data.frame.radius : *std::max_element(distances.begin(), distances.end());
  double radius = ring;
  std::vector<FigureCamera> cameras = model.cameras;
  if (live) {
    FigureCamera here;
    here.cam_from_world = data.live->cam_from_world;
    if (!cameras.empty()) {
      here.width_over_height = cameras.front().width_over_height;
      here.focal_over_height = cameras.front().focal_over_height;
    }
    here.color = ModelViewLiveColor().cast<float>() / 255.0f;
    cameras.push_back(here);
    // A wild live pose must not shrink the model to a dot.
    radius = std::max(radius, std::min(2.0 * ring, (CameraCenter(here.cam_from_world) - data.frame.center).norm()));
  }
  std::sort(distances.begin(), distances.end());
  const double median = distances.empty() ? ring : distances[distances.size() / 2];
  Scene scene = CamerasScene(model.points, model.colors, cameras, 0.15 * median);
  scene.point_size_px = 2.0f;
  // The cameras stand near a horizontal ring, which the wide view holds whole at well under its radius (the
  // orbit frames a ball in the view's height).
  model_view_camera_ = ViewCamera::Orbit(data.frame.center, 0.7 * std::max(radius, 1e-9), data.frame.sfm_from_object,
                                         -60.0, 35.0, width, height);
  SceneRenderOptions render;
  render.background = Eigen::Vector3f(0.08f, 0.08f, 0.09f);
  StatusOr<cv::Mat> image = renderer_->Render(scene, model_view_camera_, render);
  VS_RETURN_IF_ERROR(image.status());
  model_view_image_ = *image;
  model_view_key_ = key;
  model_view_cameras_ = static_cast<int>(model.cameras.size());
  model_view_points_ = static_cast<int>(model.points.size());
  return model_view_image_;
}

StatusOr<CaptureScreen::Frame> CaptureScreen::Draw(const CaptureScreenData& data, const GuiInput& input, int width,
                                                   int height) {
  layout_ = CaptureScreenLayout();
  const double panel_w = std::max(280.0, width / 4.0);
  const double strip_h = std::clamp(height / 7.5, 72.0, 140.0);
  const double left_w = width - panel_w;
  const double left_h = height - strip_h;

  // The icosahedron, seen from where the live camera is (else from the last
  // shot), drawn before the frame: the scene renderer uses the context too.
  const bool localized = data.live && data.live->localized;
  cv::Mat icosahedron_image;
  const int ico_w = static_cast<int>(panel_w) - 16, ico_h = static_cast<int>((panel_w - 16) * 0.62);
  // The model view below it, as wide and shorter, where the panel leaves
  // room for at least ~5 lines of words above the buttons (four of 34 px
  // and their spacing, as drawn below).
  const double buttons_top_px = std::floor(left_h - 4 * (34.0 + 6));
  const double room = buttons_top_px - 8 - (8 + ico_h + 4) - 4;
  const int model_h = static_cast<int>(std::min(0.5 * ico_w, room - 110.0));
  const bool model_view_fits = model_h >= 80;
  cv::Mat model_view_image;
  if (model_view_fits && data.model && data.has_frame) {
    StatusOr<cv::Mat> image = ModelViewImage(data, ico_w, model_h);
    VS_RETURN_IF_ERROR(image.status());
    model_view_image = *image;
    layout_.model_view_camera = model_view_camera_;
    layout_.model_view_cameras = model_view_cameras_;
    layout_.model_view_points = model_view_points_;
  }
  if (data.has_frame && data.faces.size() == static_cast<size_t>(Icosahedron::kNumFaces)) {
    IcosahedronFigure figure;
    figure.faces = data.faces;
    std::optional<SphericalPose> seen_from;
    if (localized) seen_from = data.frame.CameraSpherical(data.live->cam_from_world);
    else if (data.hint.from_image_id != kInvalidImageId) seen_from = data.hint.from;
    if (seen_from) figure.camera_direction = DirectionOf(*seen_from);
    if (data.hint.has_target) figure.target_direction = DirectionOf(data.hint.target);
    const double azimuth = seen_from ? seen_from->azimuth_deg : 30.0;
    const double elevation = seen_from ? std::clamp(seen_from->elevation_deg, -60.0, 75.0) : 30.0;
    SceneRenderOptions render;
    render.background = Eigen::Vector3f(0.08f, 0.08f, 0.09f);
    layout_.icosahedron_view =
        ViewCamera::Orbit(Eigen::Vector3d::Zero(), 1.5, Eigen::Matrix3d::Identity(), azimuth, elevation, ico_w, ico_h);
    StatusOr<cv::Mat> image = renderer_->Render(IcosahedronScene(Icosahedron(), figure), layout_.icosahedron_view, render);
    VS_RETURN_IF_ERROR(image.status());
    icosahedron_image = *image;
  }

  VS_RETURN_IF_ERROR(layer_->BeginFrame(width, height, input));
  Frame out;
  for (char key : input.keys) {
    out.actions.shoot |= key == ' ';
    out.actions.toggle_auto |= key == 'a';
    out.actions.undo |= key == 'u' && data.can_remove_shots;
    out.actions.finish |= key == 'f';
  }
  ImGui::SetNextWindowPos(ImVec2(0, 0));
  ImGui::SetNextWindowSize(ImVec2(static_cast<float>(width), static_cast<float>(height)));
  ImGui::Begin("capture", nullptr,
               ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_NoMove | ImGuiWindowFlags_NoSavedSettings |
                   ImGuiWindowFlags_NoBringToFrontOnFocus);
  ImDrawList* draw = ImGui::GetWindowDrawList();

  // The camera image, fitted into the left area.
  Eigen::AlignedBox2d preview = Box(0, 0, left_w, left_h);
  if (!data.preview.empty()) {
    const double scale = std::min(left_w / data.preview.cols, left_h / data.preview.rows);
    const double w = data.preview.cols * scale, h = data.preview.rows * scale;
    preview = Box((left_w - w) / 2, (left_h - h) / 2, (left_w + w) / 2, (left_h + h) / 2);
    draw->AddImage(layer_->Texture("preview", data.preview), ToIm(preview.min()), ToIm(preview.max()));
  } else {
    draw->AddRectFilled(ToIm(preview.min()), ToIm(preview.max()), IM_COL32(30, 30, 30, 255));
  }
  layout_.preview = preview;

  // The hint arrow from the middle of the image.
  if (localized && data.has_frame)
    layout_.arrow = ComputeHintArrow(data.live->cam_from_world, data.frame, data.hint, data.hint_options);
  const Eigen::Vector2d middle = preview.center();
  const double full = 0.38 * std::min(preview.sizes().x(), preview.sizes().y());
  if (layout_.arrow.valid && layout_.arrow.at_target) {
    draw->AddCircle(ToIm(middle), static_cast<float>(0.15 * full), Rgb(WouldRegisterColor()), 48, 6.0f);
  } else if (layout_.arrow.valid) {
    const Eigen::Vector2d d = layout_.arrow.direction;
    const Eigen::Vector2d head = middle + d * full * layout_.arrow.length_fraction;
    const Eigen::Vector2d side(-d.y(), d.x());
    const double head_len = std::min(0.18 * full, 0.5 * (head - middle).norm());
    const Eigen::Vector2d base = head - d * head_len;
    draw->AddLine(ToIm(middle), ToIm(base), Rgb(ArrowColor()), 9.0f);
    draw->AddTriangleFilled(ToIm(head), ToIm(base + side * head_len * 0.6), ToIm(base - side * head_len * 0.6),
                            Rgb(ArrowColor()));
    layout_.arrow_tail = middle;
    layout_.arrow_head = head;
  }

  // Would a shot here register?
  layout_.banner = Box(preview.min().x(), preview.min().y(), preview.max().x(), preview.min().y() + 30);
  Eigen::Vector3i banner_color(90, 90, 90);
  std::string banner = "no model to localize against yet: take the first shots";
  if (data.complete) {
    banner_color = WouldRegisterColor();
    banner = "COMPLETE: every reachable face is covered; press Finish";
  } else if (data.live && !data.live->localized) {
    banner_color = WouldNotRegisterColor();
    banner = "not localized: " + data.live->message;
  } else if (localized && data.live->would_register) {
    banner_color = WouldRegisterColor();
    banner = "a shot here would register";
  } else if (localized) {
    banner_color = WouldNotRegisterColor();
    banner = "a shot here would NOT register: " + data.live->message;
  }
  // Long reasons wrap inside the image's width; the banner grows to hold them.
  const float wrap = static_cast<float>(std::max(40.0, layout_.banner.sizes().x() - 20.0));
  const ImVec2 text_size = ImGui::CalcTextSize(banner.c_str(), nullptr, false, wrap);
  layout_.banner.max().y() = std::max(layout_.banner.max().y(), layout_.banner.min().y() + text_size.y + 16.0);
  draw->AddRectFilled(ToIm(layout_.banner.min()), ToIm(layout_.banner.max()), Rgb(banner_color, 230));
  draw->AddText(ImGui::GetFont(), ImGui::GetFontSize(), ToIm(layout_.banner.min() + Eigen::Vector2d(10, 8)),
                IM_COL32(255, 255, 255, 255), banner.c_str(), nullptr, wrap);
  double text_y = layout_.banner.max().y() + 6;
  auto overlay_line = [&](const std::string& text, ImU32 color) {
    const ImVec2 size = ImGui::CalcTextSize(text.c_str());
    const ImVec2 at(static_cast<float>(preview.min().x() + 10), static_cast<float>(text_y));
    draw->AddRectFilled(ImVec2(at.x - 4, at.y - 2), ImVec2(at.x + size.x + 4, at.y + size.y + 2),
                        IM_COL32(0, 0, 0, 160));
    draw->AddText(at, color, text.c_str());
    text_y += size.y + 8;
    return Box(at.x - 4, at.y - 2, at.x + size.x + 4, at.y + size.y + 2);
  };
  if (layout_.arrow.valid) overlay_line(layout_.arrow.at_target ? "at the hint: shoot" : layout_.arrow.words,
                                        Rgb(ArrowColor()));
  for (const LiveFeedbackItem& item : data.feedback)
    layout_.feedback_lines.push_back(overlay_line(item.message, Rgb(FeedbackColor())));

  // The right panel.
  const double px = left_w + 8;
  ImGui::SetCursorScreenPos(ImVec2(static_cast<float>(px), 8.0f));
  if (!icosahedron_image.empty()) {
    ImGui::Image(layer_->Texture("icosahedron", icosahedron_image), ImVec2(static_cast<float>(ico_w),
                                                                             static_cast<float>(ico_h)));
    layout_.icosahedron = LastItemBox();
  } else {
    ImGui::Dummy(ImVec2(static_cast<float>(ico_w), static_cast<float>(ico_h)));
    layout_.icosahedron = LastItemBox();
  }
  if (model_view_fits) {
    // Shown 1:1 at whole pixels, so a test can read what the recorded camera projects.
    const ImVec2 at(static_cast<float>(std::round(px)), static_cast<float>(std::round(layout_.icosahedron.max().y() + 4)));
    ImGui::SetCursorScreenPos(at);
    const ImVec2 size(static_cast<float>(ico_w), static_cast<float>(model_h));
    if (!model_view_image.empty()) {
      ImGui::Image(layer_->Texture("model_view", model_view_image), size);
    } else {
      draw->AddRectFilled(at, ImVec2(at.x + size.x, at.y + size.y), IM_COL32(20, 20, 23, 255));
      draw->AddText(ImVec2(at.x + 8, at.y + 6), IM_COL32(150, 150, 150, 255), "no model yet");
      ImGui::Dummy(size);
    }
    layout_.model_view = LastItemBox();
  }
  // The words, in a box of their own above the buttons (long reasons scroll there).
  const float button_w = static_cast<float>(panel_w - 16), button_h = 34.0f;
  const float buttons_top = static_cast<float>(left_h - 4 * (button_h + 6));
  const float text_top = ImGui::GetCursorScreenPos().y;
  ImGui::SetCursorScreenPos(ImVec2(static_cast<float>(px), text_top));
  ImGui::BeginChild("panel_text", ImVec2(button_w, std::max(40.0f, buttons_top - text_top - 8.0f)), false);
  ImGui::PushTextWrapPos(0.0f);
  int reachable = 0, covered = 0;
  for (const FaceCertainty& face : data.faces) {
    reachable += face.reachable ? 1 : 0;
    covered += face.reachable && face.certainty >= data.hint_options.certain_threshold ? 1 : 0;
  }
  ImGui::Text("coverage %d / %d faces", covered, reachable);
  ImGui::ProgressBar(reachable > 0 ? static_cast<float>(covered) / reachable : 0.0f, ImVec2(-1.0f, 0));
  ImGui::TextWrapped("next: %s", data.hint.message.c_str());
  if (data.last_status) {
    const Eigen::Vector3i c = StatusColor(*data.last_status);
    ImGui::PushStyleColor(ImGuiCol_Text, ImVec4(c.x() / 255.f, c.y() / 255.f, c.z() / 255.f, 1.f));
    ImGui::TextWrapped("last shot: %s", data.last_message.c_str());
    ImGui::PopStyleColor();
  }
  ImGui::PopTextWrapPos();
  ImGui::EndChild();
  float button_y = buttons_top;
  auto button = [&](const char* label, Eigen::AlignedBox2d* box) {
    ImGui::SetCursorScreenPos(ImVec2(static_cast<float>(px), button_y));
    const bool pressed = ImGui::Button(label, ImVec2(button_w, button_h));
    *box = LastItemBox();
    button_y += button_h + 6;
    return pressed;
  };
  out.actions.shoot |= button("Shoot  [space]", &layout_.shoot_button);
  out.actions.toggle_auto |= button(data.auto_shoot ? "Auto: on  [a]" : "Auto: off  [a]", &layout_.auto_button);
  if (!data.can_remove_shots) ImGui::BeginDisabled();
  out.actions.undo |= button("Undo last shot  [u]", &layout_.undo_button);
  if (!data.can_remove_shots) {
    ImGui::EndDisabled();
    if (ImGui::IsItemHovered(ImGuiHoveredFlags_AllowWhenDisabled))
      ImGui::SetTooltip("this loop cannot take a shot back out of the model");
  }
  out.actions.finish |= button("Finish  [f]", &layout_.finish_button);

  // The strip of shots: tiles shrink (down to 24 px wide) until every shot
  // fits; beyond that the newest are shown.
  const double full_tile_h = strip_h - 12;
  const double fitting_w = data.shots.empty() ? 1e9 : (left_w - 6) / data.shots.size() - 6;
  const double tile_w = std::clamp(fitting_w, 24.0, full_tile_h * 4.0 / 3.0);
  const double tile_h = std::min(full_tile_h, tile_w * 0.75 + 0.5 * (full_tile_h - tile_w * 0.75));
  const int fit = std::max(1, static_cast<int>((left_w - 6) / (tile_w + 6)));
  const size_t first = data.shots.size() > static_cast<size_t>(fit) ? data.shots.size() - fit : 0;
  layout_.tiles.assign(data.shots.size(), Eigen::AlignedBox2d());
  for (size_t i = first; i < data.shots.size(); ++i) {
    const ShotTile& tile = data.shots[i];
    const double x = 6 + (i - first) * (tile_w + 6), y = left_h + 6;
    const Eigen::AlignedBox2d box = Box(x, y, x + tile_w, y + tile_h);
    layout_.tiles[i] = box;
    draw->AddRectFilled(ToIm(box.min()), ToIm(box.max()), Rgb(StatusColor(tile.status)));
    const Eigen::Vector2d inset(4, 4);
    if (!tile.thumbnail.empty())
      draw->AddImage(layer_->Texture("tile" + std::to_string(tile.id), tile.thumbnail), ToIm(box.min() + inset),
                     ToIm(box.max() - inset));
    const std::string number = std::to_string(tile.id);
    draw->AddText(ToIm(box.min() + Eigen::Vector2d(6, 4)), IM_COL32(255, 255, 255, 255), number.c_str());
    ImGui::SetCursorScreenPos(ToIm(box.min()));
    ImGui::InvisibleButton(("tile" + std::to_string(tile.id)).c_str(), ImVec2(static_cast<float>(tile_w),
                                                                             static_cast<float>(tile_h)),
                           ImGuiButtonFlags_MouseButtonRight);
    if (ImGui::IsItemHovered())
      ImGui::SetTooltip("shot %d: %s%s%s", tile.id, ShotStatusName(tile.status), tile.reason.empty() ? "" : ": ",
                        tile.reason.c_str());
    if (data.can_remove_shots && ImGui::IsItemClicked(ImGuiMouseButton_Right)) out.actions.remove_shot = tile.id;
  }
  ImGui::End();

  StatusOr<cv::Mat> image = layer_->EndFrameToImage();
  VS_RETURN_IF_ERROR(image.status());
  out.image = std::move(*image);
  return out;
}

}  // namespace viewsphere
