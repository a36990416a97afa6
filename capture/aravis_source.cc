#include "capture/aravis_source.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <string_view>
#include <utility>

#include <arv.h>
#include <opencv2/imgproc.hpp>

#include "capture/source_registry.h"
#include "capture/uri.h"

namespace viewsphere {

namespace {

// Aravis' device list and interface switches are process-wide and not
// thread-safe; every use of them goes through this mutex.
std::mutex& AravisSystemMutex() {
  static std::mutex mutex;
  return mutex;
}

// Owns the GError an Aravis call may set.
class GErrorBox {
 public:
  GErrorBox() = default;
  GErrorBox(const GErrorBox&) = delete;
  GErrorBox& operator=(const GErrorBox&) = delete;
  ~GErrorBox() { Clear(); }
  GError** out() {
    Clear();
    return &error_;
  }
  explicit operator bool() const { return error_ != nullptr; }
  const GError* get() const { return error_; }
  std::string message() const { return error_ && error_->message ? error_->message : "unknown Aravis error"; }
  bool Is(int code) const { return error_ && error_->domain == ARV_DEVICE_ERROR && error_->code == code; }
  // Errors that mean the device stopped answering.
  bool IsLost() const {
    return Is(ARV_DEVICE_ERROR_TIMEOUT) || Is(ARV_DEVICE_ERROR_NOT_CONNECTED) ||
           Is(ARV_DEVICE_ERROR_TRANSFER_ERROR);
  }
  bool IsBusy() const {
    return Is(ARV_DEVICE_ERROR_NOT_CONTROLLER) || Is(ARV_DEVICE_ERROR_PROTOCOL_ERROR_ACCESS_DENIED) ||
           Is(ARV_DEVICE_ERROR_PROTOCOL_ERROR_BUSY);
  }

 private:
  void Clear() {
    if (error_) g_error_free(error_);
    error_ = nullptr;
  }
  GError* error_ = nullptr;
};

// A wire format this backend converts, and how.
struct FormatMapping {
  PixelFormat format;
  ArvPixelFormat arv;
  int src_type;  // OpenCV type of the wire image
  int dst_type;  // OpenCV type of the delivered image
  int cvt_code;  // cv::cvtColor code, or -1 for a plain copy
};

// In order of preference when the requested format is not offered: colour
// formats first (demosaic keeps the full bandwidth), then mono.
const std::array<FormatMapping, 9>& FormatMappings() {
  static const std::array<FormatMapping, 9> kMappings = {{
      {PixelFormat::kBayerRG8, ARV_PIXEL_FORMAT_BAYER_RG_8, CV_8UC1, CV_8UC3, cv::COLOR_BayerRGGB2BGR},
      {PixelFormat::kBayerGR8, ARV_PIXEL_FORMAT_BAYER_GR_8, CV_8UC1, CV_8UC3, cv::COLOR_BayerGRBG2BGR},
      {PixelFormat::kBayerGB8, ARV_PIXEL_FORMAT_BAYER_GB_8, CV_8UC1, CV_8UC3, cv::COLOR_BayerGBRG2BGR},
      {PixelFormat::kBayerBG8, ARV_PIXEL_FORMAT_BAYER_BG_8, CV_8UC1, CV_8UC3, cv::COLOR_BayerBGGR2BGR},
      {PixelFormat::kRGB8, ARV_PIXEL_FORMAT_RGB_8_PACKED, CV_8UC3, CV_8UC3, cv::COLOR_RGB2BGR},
      {PixelFormat::kBGR8, ARV_PIXEL_FORMAT_BGR_8_PACKED, CV_8UC3, CV_8UC3, -1},
      {PixelFormat::kYUYV, ARV_PIXEL_FORMAT_YUV_422_YUYV_PACKED, CV_8UC2, CV_8UC3, cv::COLOR_YUV2BGR_YUYV},
      {PixelFormat::kGray8, ARV_PIXEL_FORMAT_MONO_8, CV_8UC1, CV_8UC1, -1},
      {PixelFormat::kGray16, ARV_PIXEL_FORMAT_MONO_16, CV_16UC1, CV_16UC1, -1},
  }};
  return kMappings;
}

const FormatMapping* FindMapping(PixelFormat format) {
  for (const FormatMapping& m : FormatMappings())
    if (m.format == format) return &m;
  return nullptr;
}

const FormatMapping* FindMapping(ArvPixelFormat arv) {
  for (const FormatMapping& m : FormatMappings())
    if (m.arv == arv) return &m;
  return nullptr;
}

// Largest value <= `value` on the grid min + k*increment, within [min, max].
int64_t ClampToGrid(int64_t value, int64_t min, int64_t max, int64_t increment) {
  value = std::clamp(value, min, std::max(min, max));
  if (increment > 1) value = min + (value - min) / increment * increment;
  return value;
}

std::string Join(const std::vector<std::string>& parts, const char* separator) {
  std::string out;
  for (const std::string& p : parts) out += (out.empty() ? "" : separator) + p;
  return out;
}

// Pixel pitch in micrometres from GenICam, or 0. SFNC's SensorPixelWidth is
// the pitch; "PixelSize" is only used when a vendor made it a float (in SFNC
// it is the enumeration of bits per pixel).
double ReadPixelPitchUm(ArvDevice* device) {
  for (const char* feature : {"SensorPixelWidth", "PixelSize"}) {
    ArvGcNode* node = arv_device_get_feature(device, feature);
    if (!node || !ARV_IS_GC_FLOAT(node)) continue;
    GErrorBox error;
    double value = arv_gc_float_get_value(ARV_GC_FLOAT(node), error.out());
    if (!error && value > 0.0 && value < 1000.0) return value;
  }
  return 0.0;
}

// Releases streams and cameras whose device is gone on background threads:
// Aravis' GigE Vision finalizers retry their register writes ("leave control",
// stream channel reset) for seconds each, which Stop() and Close() should not
// wait for. The threads are joined at exit.
class LostCameraReaper {
 public:
  static LostCameraReaper& Get() {
    static LostCameraReaper reaper;
    return reaper;
  }
  void Release(gpointer object) {
    std::lock_guard<std::mutex> lock(mutex_);
    threads_.emplace_back([object] { g_object_unref(object); });
  }
  ~LostCameraReaper() {
    std::lock_guard<std::mutex> lock(mutex_);
    for (std::thread& t : threads_) t.join();
  }

 private:
  std::mutex mutex_;
  std::vector<std::thread> threads_;
};

// Runs on Aravis' heartbeat thread; only flips the shared flag.
void OnControlLost(ArvDevice*, gpointer user_data) {
  static_cast<std::shared_ptr<std::atomic<bool>>*>(user_data)->get()->store(true);
}

void DeleteLostFlag(gpointer user_data, GClosure*) {
  delete static_cast<std::shared_ptr<std::atomic<bool>>*>(user_data);
}

std::optional<double> AsDouble(const ControlValue& value) {
  if (const double* d = std::get_if<double>(&value)) return *d;
  if (const int64_t* i = std::get_if<int64_t>(&value)) return static_cast<double>(*i);
  return std::nullopt;
}

std::optional<int64_t> AsInt(const ControlValue& value) {
  if (const int64_t* i = std::get_if<int64_t>(&value)) return *i;
  if (const double* d = std::get_if<double>(&value))
    if (std::floor(*d) == *d) return static_cast<int64_t>(*d);
  return std::nullopt;
}

std::optional<bool> AsBool(const ControlValue& value) {
  if (const bool* b = std::get_if<bool>(&value)) return *b;
  return std::nullopt;
}

constexpr const char* kWhiteBalanceAutoFeature = "BalanceWhiteAuto";  // SFNC

// An IPv4 address and prefix length: 32 for one address, less for a subnet.
struct Ipv4Range {
  uint32_t address = 0;
  int prefix = 32;
  bool Contains(uint32_t other) const { return prefix == 0 || ((address ^ other) >> (32 - prefix)) == 0; }
};

// Dotted quad "a.b.c.d": four decimal numbers 0..255 of 1-3 digits, nothing else.
std::optional<uint32_t> ParseIpv4(std::string_view text) {
  uint32_t value = 0;
  for (int part = 0; part < 4; ++part) {
    if (part > 0) {
      if (text.empty() || text.front() != '.') return std::nullopt;
      text.remove_prefix(1);
    }
    size_t digits = 0;
    uint32_t number = 0;
    while (digits < text.size() && digits < 4 && text[digits] >= '0' && text[digits] <= '9')
      number = number * 10 + static_cast<uint32_t>(text[digits++] - '0');
    if (digits == 0 || digits > 3 || number > 255) return std::nullopt;
    text.remove_prefix(digits);
    value = (value << 8) | number;
  }
  if (!text.empty()) return std::nullopt;
  return value;
}

// "192.168.1.20" or "192.168.1.0/24" (prefix 0..32).
std::optional<Ipv4Range> ParseIpv4Range(std::string_view text) {
  Ipv4Range range;
  const size_t slash = text.find('/');
  std::optional<uint32_t> address = ParseIpv4(text.substr(0, slash));
  if (!address) return std::nullopt;
  range.address = *address;
  if (slash != std::string_view::npos) {
    const std::string_view prefix = text.substr(slash + 1);
    if (prefix.empty() || prefix.size() > 2 ||
        !std::all_of(prefix.begin(), prefix.end(), [](char c) { return c >= '0' && c <= '9'; }))
      return std::nullopt;
    range.prefix = std::stoi(std::string(prefix));
    if (range.prefix > 32) return std::nullopt;
  }
  return range;
}

bool IsInterfaceName(const std::string& name) {
  const std::vector<std::string>& names = AravisInterfaceNames();
  return std::find(names.begin(), names.end(), name) != names.end();
}

std::string InterfaceNamesText() { return Join(AravisInterfaceNames(), ", "); }

// The interface singleton for one of AravisInterfaceNames(); nullptr when
// this Aravis was built without it.
ArvInterface* InterfaceInstance(const std::string& name) {
  if (name == "Fake") return arv_fake_interface_get_instance();
  if (name == "GigEVision") return arv_gv_interface_get_instance();
#if ARAVIS_HAS_USB
  if (name == "USB3Vision") return arv_uv_interface_get_instance();
#endif
  return nullptr;
}

// One device an interface's discovery lists.
struct ListedDevice {
  std::string id, physical_id, address, serial, vendor, model;
  // Matches a URI's device id the way Aravis does: id, physical id or address.
  bool Matches(const std::string& wanted) const {
    return wanted == id || wanted == physical_id || wanted == address;
  }
  std::string Text() const { return "'" + id + "'" + (address.empty() || address == "0.0.0.0" ? "" : " at " + address); }
};

// Runs the interface's discovery (GigE Vision: about a second of waiting for
// answers). The caller holds AravisSystemMutex().
std::vector<ListedDevice> ListInterface(ArvInterface* iface) {
  arv_interface_update_device_list(iface);
  auto text = [](const char* s) { return std::string(s ? s : ""); };
  std::vector<ListedDevice> devices;
  for (unsigned i = 0; i < arv_interface_get_n_devices(iface); ++i)
    devices.push_back(ListedDevice{text(arv_interface_get_device_id(iface, i)),
                                   text(arv_interface_get_device_physical_id(iface, i)),
                                   text(arv_interface_get_device_address(iface, i)),
                                   text(arv_interface_get_device_serial_nbr(iface, i)),
                                   text(arv_interface_get_device_vendor(iface, i)),
                                   text(arv_interface_get_device_model(iface, i))});
  return devices;
}

std::string ListedText(const std::vector<ListedDevice>& devices) {
  if (devices.empty()) return "no cameras";
  std::vector<std::string> names;
  for (const ListedDevice& d : devices) names.push_back(d.Text());
  return std::to_string(devices.size()) + (devices.size() == 1 ? " camera: " : " cameras: ") + Join(names, ", ");
}

// Whether an opened camera is the one a URI's device id names: by its serial,
// its DeviceID feature or Aravis' "<vendor>-<model>-<serial>" id.
bool CameraHasId(ArvCamera* camera, const std::string& id) {
  GErrorBox error;
  auto text = [](const char* s) { return std::string(s ? s : ""); };
  const std::string vendor = text(arv_camera_get_vendor_name(camera, error.out()));
  const std::string model = text(arv_camera_get_model_name(camera, error.out()));
  const std::string serial = text(arv_camera_get_device_serial_number(camera, error.out()));
  const std::string device_id = text(arv_camera_get_device_id(camera, error.out()));
  return (!serial.empty() && (id == serial || id == vendor + "-" + model + "-" + serial)) ||
         (!device_id.empty() && id == device_id);
}

// Why a camera could not be opened; `name` says which: "'Fake_1'",
// "(any camera)", "at 192.168.1.20 (aravis:?address=192.168.1.20)".
Status OpenFailure(const std::string& name, const GErrorBox& error) {
  if (error.IsBusy())
    return Status(StatusCode::kBusy, "Aravis camera " + name + " is in use by another application (" +
                                         error.message() + "); close it (arv-viewer, another viewsphere) and retry");
  if (!error || error.Is(ARV_DEVICE_ERROR_NOT_FOUND))
    return Status(StatusCode::kNotFound,
                  "no Aravis camera " + name + " found (" + error.message() +
                      "); check that `viewsphere cameras` lists it, and its power, cable and network "
                      "(a GigE Vision camera must be on the same subnet as this computer)");
  return Status(StatusCode::kIoError, "cannot open Aravis camera " + name + ": " + error.message() +
                                          "; check its cable and, for USB3 Vision, the device permissions (udev rules)");
}

std::string CameraText(ArvCamera* camera) {
  GErrorBox error;
  auto text = [](const char* s) { return std::string(s ? s : "?"); };
  return text(arv_camera_get_vendor_name(camera, error.out())) + " " +
         text(arv_camera_get_model_name(camera, error.out())) + " (serial " +
         text(arv_camera_get_device_serial_number(camera, error.out())) + ")";
}

}  // namespace

// ---------------------------------------------------------------------------
// AravisOptions

const std::vector<std::string>& AravisInterfaceNames() {
  static const std::vector<std::string> kNames = {"Fake", "GigEVision", "USB3Vision"};
  return kNames;
}

Status AravisOptions::Check() const {
  if (packet_size != 0 && (packet_size < 64 || packet_size > 65535))
    return Status(StatusCode::kInvalidArgument,
                  "aravis packet_size " + std::to_string(packet_size) +
                      " is outside 64..65535 bytes; use e.g. 1500 for a standard network or 8000 with jumbo frames");
  if (probe_ms < 100 || probe_ms > 600000)
    return Status(StatusCode::kInvalidArgument,
                  "aravis probe_ms " + std::to_string(probe_ms) + " is outside 100..600000 ms");
  if (device_id.find_first_of("?&") != std::string::npos)
    return Status(StatusCode::kInvalidArgument, "aravis device id '" + device_id + "' contains '?' or '&'");
  if (!interface_name.empty() && !IsInterfaceName(interface_name))
    return Status(StatusCode::kInvalidArgument, "aravis interface '" + interface_name +
                                                    "' is not an Aravis interface; use one of " + InterfaceNamesText());
  if (!address.empty() && !ParseIpv4Range(address))
    return Status(StatusCode::kInvalidArgument,
                  "aravis address '" + address +
                      "' is not an IPv4 address or subnet; write e.g. address=192.168.1.20 or address=192.168.1.0/24");
  if (!address.empty() && !interface_name.empty() && interface_name != "GigEVision")
    return Status(StatusCode::kInvalidArgument, "aravis address= is for GigEVision cameras, not interface " +
                                                    interface_name + "; drop one of them");
  return Status::Ok();
}

StatusOr<AravisOptions> AravisOptions::FromLocation(const std::string& location) {
  StatusOr<UriLocation> uri = ParseUriLocation("aravis", location);
  if (!uri.ok()) return uri.status();
  VS_RETURN_IF_ERROR(uri->RejectUnknownKeys({"packet_size", "probe_ms", "interface", "address"}));
  AravisOptions options;
  options.device_id = uri->path;
  const std::string in_uri = " in '" + uri->uri() + "'";
  for (const UriParam& param : uri->params) {
    if (param.key == "interface") {
      if (!IsInterfaceName(param.value))
        return Status(StatusCode::kInvalidArgument, "interface=" + param.value + in_uri +
                                                        " is not an Aravis interface; use one of " +
                                                        InterfaceNamesText() + " (names are case-sensitive)");
      options.interface_name = param.value;
      continue;
    }
    if (param.key == "address") {
      if (!ParseIpv4Range(param.value))
        return Status(StatusCode::kInvalidArgument,
                      "address=" + param.value + in_uri +
                          " is not an IPv4 address or subnet; write e.g. address=192.168.1.20 (that camera) or "
                          "address=192.168.1.0/24 (the first camera, or the device id's, on that subnet)");
      options.address = param.value;
      continue;
    }
    StatusOr<int64_t> value =
        ParseUriInt(*uri, param, std::numeric_limits<int>::min(), std::numeric_limits<int>::max());
    if (!value.ok()) return value.status();
    (param.key == "packet_size" ? options.packet_size : options.probe_ms) = static_cast<int>(*value);
  }
  if (!options.address.empty() && !options.interface_name.empty() && options.interface_name != "GigEVision")
    return Status(StatusCode::kInvalidArgument, "address=" + options.address + in_uri +
                                                    " is for GigEVision cameras, but interface=" +
                                                    options.interface_name + "; drop one of them");
  VS_RETURN_IF_ERROR(options.Check());
  return options;
}

std::string AravisOptions::ToUri() const {
  std::vector<UriParam> query;
  AravisOptions defaults;
  if (packet_size != defaults.packet_size) query.push_back({"packet_size", std::to_string(packet_size)});
  if (probe_ms != defaults.probe_ms) query.push_back({"probe_ms", std::to_string(probe_ms)});
  if (!interface_name.empty()) query.push_back({"interface", interface_name});
  if (!address.empty()) query.push_back({"address", address});
  return FormatUri("aravis", device_id, query);
}

// ---------------------------------------------------------------------------
// AravisSource: lifecycle

AravisSource::AravisSource(AravisOptions options)
    : options_(std::move(options)), control_lost_(std::make_shared<std::atomic<bool>>(false)) {
  VS_CHECK_MSG(options_.Check().ok(), options_.Check().message());
  info_.uri = options_.ToUri();
  info_.backend = "aravis";
  info_.model = options_.device_id;
}

AravisSource::~AravisSource() { Close(); }

std::string AravisSource::DeviceName() const {
  std::string id = options_.device_id.empty() ? std::string("(first camera)") : options_.device_id;
  return "'" + id + "' (" + info_.uri + ")";
}

Status AravisSource::LostStatus(const std::string& why) const {
  return Status(StatusCode::kDeviceLost,
                "lost Aravis camera " + DeviceName() + ": " + why +
                    "; check its power and cable or network link, then close and reopen the source "
                    "(`viewsphere cameras` lists the cameras Aravis can see)");
}

StatusOr<ArvCamera*> AravisSource::OpenPinned() const {
  const std::string& id = options_.device_id;
  const std::string& uri = info_.uri;
  // address= is GigE Vision's (Check() refused it with another interface).
  const std::string iface_name = options_.interface_name.empty() ? "GigEVision" : options_.interface_name;
  ArvInterface* iface = InterfaceInstance(iface_name);
  if (iface == nullptr)
    return Status(StatusCode::kUnavailable, "this Aravis was built without the " + iface_name + " interface that " +
                                                uri + " asks for; use an Aravis built with it");
  std::optional<Ipv4Range> range;
  if (!options_.address.empty()) range = ParseIpv4Range(options_.address);  // Check() parsed it
  GErrorBox error;
  // Opens through this interface only (never another one's device of the same id).
  auto open_on = [&](const std::string& open_name) -> ArvCamera* {
    ArvDevice* device = arv_interface_open_device(iface, open_name.c_str(), error.out());
    if (device == nullptr) return nullptr;
    ArvCamera* camera = arv_camera_new_with_device(device, error.out());  // holds its own reference
    g_object_unref(device);
    return camera;
  };

  // One address: opened directly (a unicast GVCP discovery to it), whether or
  // not it answers broadcasts; a device id must then be that camera's.
  if (range && range->prefix == 32) {
    const std::string address = options_.address.substr(0, options_.address.find('/'));  // without a "/32"
    ArvCamera* camera = open_on(address);
    if (camera == nullptr) return OpenFailure("at " + address + " (" + uri + ")", error);
    if (id.empty() || CameraHasId(camera, id)) return camera;
    for (const ListedDevice& d : ListInterface(iface))  // ids the features do not spell
      if (d.address == address && d.Matches(id)) return camera;
    Status status(StatusCode::kNotFound,
                  "the Aravis camera at " + address + " is " + CameraText(camera) + ", not '" + id + "' (" + uri +
                      "); drop the device id, or correct it or the address (`viewsphere cameras` lists each camera "
                      "with its interface and address)");
    g_object_unref(camera);
    return status;
  }

  // Discovery on this interface only, within the subnet if one is given.
  std::vector<ListedDevice> listed = ListInterface(iface);
  const ListedDevice* found = nullptr;
  const ListedDevice* outside = nullptr;  // the device id, listed outside the subnet
  for (const ListedDevice& d : listed) {
    if (!id.empty() && !d.Matches(id)) continue;
    std::optional<uint32_t> address = ParseIpv4(d.address);
    if (range && !(address && range->Contains(*address))) {
      if (outside == nullptr) outside = &d;
      continue;
    }
    found = &d;
    break;
  }
  if (found != nullptr) {
    // GigE Vision by the address it answered from, so that the stream goes
    // out on the host interface that reaches the camera (by id, Aravis may
    // pick another: loopback cameras then never receive their stream).
    const bool by_address = iface_name == "GigEVision" && ParseIpv4(found->address).has_value();
    ArvCamera* camera = open_on(by_address ? found->address : found->id);
    if (camera == nullptr) return OpenFailure(found->Text() + " on interface " + iface_name + " (" + uri + ")", error);
    return camera;
  }
  // A GigE Vision camera named by an address that did not answer broadcasts.
  if (iface_name == "GigEVision" && !range && ParseIpv4(id)) {
    if (ArvCamera* camera = open_on(id)) return camera;
  }

  const std::string where = "interface " + iface_name + (range ? " in subnet " + options_.address : "");
  std::string message = (id.empty() ? "no Aravis camera found on " + where : "Aravis camera '" + id +
                                                                                 "' not found on " + where) +
                        " (" + uri + "); " + iface_name + " lists " + ListedText(listed);
  if (outside != nullptr) {
    AravisOptions there = options_;
    there.address = outside->address;
    message += "; it is at address " + outside->address + ", outside " + options_.address + ": use " + there.ToUri();
  } else if (!id.empty()) {
    for (const std::string& other : AravisInterfaceNames()) {
      ArvInterface* other_iface = other == iface_name ? nullptr : InterfaceInstance(other);
      if (other_iface == nullptr) continue;
      for (const ListedDevice& d : ListInterface(other_iface)) {
        if (!d.Matches(id)) continue;
        AravisOptions there = options_;
        there.interface_name = other;
        there.address.clear();
        message += "; it is on interface " + other + ": use " + there.ToUri();
        break;
      }
    }
  }
  return Status(StatusCode::kNotFound, message + "; `viewsphere cameras` lists each camera with its interface");
}

Status AravisSource::DoOpen() {
  const std::string& id = options_.device_id;
  GErrorBox error;
  ArvCamera* camera = nullptr;
  if (!options_.interface_name.empty() || !options_.address.empty()) {
    std::lock_guard<std::mutex> system_lock(AravisSystemMutex());
    StatusOr<ArvCamera*> pinned = OpenPinned();
    if (!pinned.ok()) return pinned.status();
    camera = *pinned;
  } else {
    std::lock_guard<std::mutex> system_lock(AravisSystemMutex());
    if (id.rfind("Fake", 0) == 0) arv_enable_interface("Fake");
    std::string open_name = id;
    // A GigE Vision camera on loopback (Aravis' fake) answers discovery on every
    // interface; opened by id, Aravis may pick a non-loopback interface as the
    // stream destination, which loopback cannot reach. Open it by address.
    if (!id.empty() && id.rfind("Fake", 0) != 0 && !g_hostname_is_ip_address(id.c_str())) {
      arv_update_device_list();
      for (unsigned i = 0; i < arv_get_n_devices(); ++i) {
        const char* device_id = arv_get_device_id(i);
        const char* address = arv_get_device_address(i);
        if (device_id && address && id == device_id && std::string(address).rfind("127.", 0) == 0)
          open_name = address;
      }
    }
    camera = arv_camera_new(open_name.empty() ? nullptr : open_name.c_str(), error.out());
    if (!camera) return OpenFailure(id.empty() ? std::string("(any camera)") : "'" + id + "'", error);
  }

  std::lock_guard<std::mutex> lock(camera_mutex_);
  camera_ = camera;
  // Out-of-range writes fail instead of being sent to the device as they are.
  arv_camera_set_range_check_policy(camera_, ARV_RANGE_CHECK_POLICY_ENABLE);
  is_gv_ = arv_camera_is_gv_device(camera_);
  ArvDevice* device = arv_camera_get_device(camera_);
  if (is_gv_ && !arv_gv_device_is_controller(ARV_GV_DEVICE(device))) {
    g_object_unref(camera_);
    camera_ = nullptr;
    return Status(StatusCode::kBusy, "Aravis camera " + DeviceName() +
                                         " is controlled by another application (GigE Vision control channel "
                                         "privilege); close it (arv-viewer, another viewsphere) and retry");
  }

  GErrorBox info_error;
  const char* vendor = arv_camera_get_vendor_name(camera_, info_error.out());
  const char* model = arv_camera_get_model_name(camera_, info_error.out());
  const char* serial = arv_camera_get_device_serial_number(camera_, info_error.out());
  info_.model = std::string(vendor ? vendor : "") + (vendor && model ? " " : "") + (model ? model : "");
  if (info_.model.empty()) info_.model = id;
  info_.serial = serial ? serial : "";
  info_.pixel_pitch_um = ReadPixelPitchUm(device);

  control_lost_->store(false);
  lost_ = false;
  control_lost_handler_ = g_signal_connect_data(
      device, "control-lost", G_CALLBACK(OnControlLost), new std::shared_ptr<std::atomic<bool>>(control_lost_),
      DeleteLostFlag, GConnectFlags(0));
  return Status::Ok();
}

ConfigStatus AravisSource::DoConfigure(StreamConfig* config, std::string* message) {
  std::lock_guard<std::mutex> lock(camera_mutex_);
  std::vector<std::string> notes;
  GErrorBox error;
  auto invalid = [&](const std::string& what) {
    *message = "Aravis camera " + DeviceName() + ": " + what;
    if (error.IsLost()) lost_ = true;
    return ConfigStatus::kInvalid;
  };
  if (lost_ || control_lost_->load()) return invalid("the camera no longer answers; reopen it");

  // Pixel format.
  guint n_formats = 0;
  gint64* raw_formats = arv_camera_dup_available_pixel_formats(camera_, &n_formats, error.out());
  if (error) return invalid("cannot list pixel formats: " + error.message());
  std::vector<ArvPixelFormat> offered(raw_formats, raw_formats + n_formats);
  g_free(raw_formats);
  auto is_offered = [&offered](const FormatMapping* m) {
    return m && std::find(offered.begin(), offered.end(), m->arv) != offered.end();
  };
  std::string offered_names;
  {
    guint n_names = 0;
    const char** names = arv_camera_dup_available_pixel_formats_as_strings(camera_, &n_names, nullptr);
    for (guint i = 0; names && i < n_names; ++i) offered_names += (i ? ", " : "") + std::string(names[i]);
    g_free(names);
  }
  const FormatMapping* chosen = nullptr;
  if (config->pixel_format == PixelFormat::kAny) {
    ArvPixelFormat current = arv_camera_get_pixel_format(camera_, nullptr);
    if (is_offered(FindMapping(current))) chosen = FindMapping(current);
  } else if (is_offered(FindMapping(config->pixel_format))) {
    chosen = FindMapping(config->pixel_format);
  }
  if (!chosen) {
    for (const FormatMapping& m : FormatMappings())
      if (is_offered(&m)) {
        chosen = &m;
        break;
      }
    if (!chosen)
      return invalid("offers none of the pixel formats viewsphere converts (it offers " + offered_names +
                     "; viewsphere needs Mono8, Mono16, RGB8, BGR8, YUYV or an 8-bit Bayer format)");
    if (config->pixel_format != PixelFormat::kAny)
      notes.push_back(std::string("pixel format ") + PixelFormatName(config->pixel_format) +
                      " is not offered (offers " + offered_names + "); using " + PixelFormatName(chosen->format));
  }
  arv_camera_set_pixel_format(camera_, chosen->arv, error.out());
  if (error) return invalid(std::string("refused pixel format ") + PixelFormatName(chosen->format) + ": " + error.message());
  config->pixel_format = chosen->format;

  // Size and offsets. Offsets go to 0 first because the width/height bounds
  // depend on them.
  bool has_offsets = arv_camera_is_region_offset_available(camera_, nullptr);
  int x = 0, y = 0, width = 0, height = 0;
  if (has_offsets) {
    arv_camera_set_integer(camera_, "OffsetX", 0, error.out());
    if (!error) arv_camera_set_integer(camera_, "OffsetY", 0, error.out());
    if (error) return invalid("cannot reset the region offset: " + error.message());
  }
  arv_camera_get_region(camera_, &x, &y, &width, &height, error.out());
  if (error) return invalid("cannot read the image region: " + error.message());
  int min_w = 1, max_w = width, min_h = 1, max_h = height;
  arv_camera_get_width_bounds(camera_, &min_w, &max_w, nullptr);
  arv_camera_get_height_bounds(camera_, &min_h, &max_h, nullptr);
  int inc_w = std::max(1, arv_camera_get_width_increment(camera_, nullptr));
  int inc_h = std::max(1, arv_camera_get_height_increment(camera_, nullptr));
  auto fit = [&notes](const char* what, int asked, int min, int max, int increment) {
    int fitted = static_cast<int>(ClampToGrid(asked, min, max, increment));
    if (fitted != asked)
      notes.push_back(std::string(what) + " " + std::to_string(asked) + " is outside " + std::to_string(min) +
                      ".." + std::to_string(max) + (increment > 1 ? " in steps of " + std::to_string(increment) : "") +
                      "; using " + std::to_string(fitted));
    return fitted;
  };
  int want_w = config->width > 0 ? fit("width", config->width, min_w, max_w, inc_w) : width;
  int want_h = config->height > 0 ? fit("height", config->height, min_h, max_h, inc_h) : height;
  arv_camera_set_integer(camera_, "Width", want_w, error.out());
  if (!error) arv_camera_set_integer(camera_, "Height", want_h, error.out());
  if (error) return invalid("refused size " + std::to_string(want_w) + "x" + std::to_string(want_h) + ": " + error.message());
  int want_x = 0, want_y = 0;
  if (has_offsets) {
    int min_x = 0, max_x = 0, min_y = 0, max_y = 0;
    arv_camera_get_x_offset_bounds(camera_, &min_x, &max_x, nullptr);
    arv_camera_get_y_offset_bounds(camera_, &min_y, &max_y, nullptr);
    // Some cameras (Aravis' fake among them) report static offset bounds; the
    // region must still lie on the sensor.
    int sensor_w = 0, sensor_h = 0;
    GErrorBox sensor_error;
    arv_camera_get_sensor_size(camera_, &sensor_w, &sensor_h, sensor_error.out());
    if (!sensor_error && sensor_w > 0 && sensor_h > 0) {
      max_x = std::min(max_x, sensor_w - want_w);
      max_y = std::min(max_y, sensor_h - want_h);
    }
    int inc_x = std::max(1, arv_camera_get_x_offset_increment(camera_, nullptr));
    int inc_y = std::max(1, arv_camera_get_y_offset_increment(camera_, nullptr));
    if (config->offset_x > 0) want_x = fit("offset_x", config->offset_x, min_x, max_x, inc_x);
    if (config->offset_y > 0) want_y = fit("offset_y", config->offset_y, min_y, max_y, inc_y);
    if (want_x > 0) arv_camera_set_integer(camera_, "OffsetX", want_x, error.out());
    if (!error && want_y > 0) arv_camera_set_integer(camera_, "OffsetY", want_y, error.out());
    if (error) return invalid("refused region offset: " + error.message());
  } else if (config->offset_x > 0 || config->offset_y > 0) {
    notes.push_back("the camera has no region offset; using offset 0,0");
  }
  arv_camera_get_region(camera_, &x, &y, &width, &height, error.out());
  if (error) return invalid("cannot read the image region back: " + error.message());
  if (width != want_w || height != want_h || x != want_x || y != want_y)
    notes.push_back("the camera set the region to " + std::to_string(width) + "x" + std::to_string(height) + "+" +
                    std::to_string(x) + "+" + std::to_string(y));
  config->width = width;
  config->height = height;
  config->offset_x = x;
  config->offset_y = y;

  // Frame rate.
  if (config->frame_rate > 0) {
    if (arv_camera_is_frame_rate_available(camera_, nullptr)) {
      double min_rate = 0, max_rate = 0;
      arv_camera_get_frame_rate_bounds(camera_, &min_rate, &max_rate, error.out());
      if (error) return invalid("cannot read the frame rate bounds: " + error.message());
      double rate = std::clamp(config->frame_rate, min_rate, std::max(min_rate, max_rate));
      arv_camera_set_frame_rate(camera_, rate, error.out());
      if (error) return invalid("refused frame rate " + std::to_string(rate) + ": " + error.message());
      double actual = arv_camera_get_frame_rate(camera_, error.out());
      if (error) return invalid("cannot read the frame rate back: " + error.message());
      if (std::abs(actual - config->frame_rate) > 1e-3 * config->frame_rate) {
        notes.push_back("frame rate " + std::to_string(config->frame_rate) + " fps is outside " +
                        std::to_string(min_rate) + ".." + std::to_string(max_rate) + " or not reachable; using " +
                        std::to_string(actual) + " fps");
        config->frame_rate = actual;
      }
    } else {
      notes.push_back("the camera has no frame rate control; it runs at its own rate");
      config->frame_rate = 0;
    }
  }

  // GigE Vision packet size.
  if (options_.packet_size > 0) {
    if (!is_gv_) {
      notes.push_back("packet_size is ignored: not a GigE Vision camera");
    } else {
      gint64 min_ps = 0, max_ps = 0;
      arv_camera_get_integer_bounds(camera_, "GevSCPSPacketSize", &min_ps, &max_ps, error.out());
      if (error) return invalid("cannot read the packet size bounds: " + error.message());
      gint64 inc_ps = std::max<gint64>(1, arv_camera_get_integer_increment(camera_, "GevSCPSPacketSize", nullptr));
      int packet_size = static_cast<int>(ClampToGrid(options_.packet_size, min_ps, max_ps, inc_ps));
      if (packet_size != options_.packet_size)
        notes.push_back("packet_size " + std::to_string(options_.packet_size) + " is outside " +
                        std::to_string(min_ps) + ".." + std::to_string(max_ps) + " in steps of " +
                        std::to_string(inc_ps) + "; using " + std::to_string(packet_size));
      arv_camera_gv_set_packet_size(camera_, packet_size, error.out());
      if (error) return invalid("refused packet size " + std::to_string(packet_size) + ": " + error.message());
    }
  }

  if (notes.empty()) return ConfigStatus::kValid;
  *message = "Aravis camera " + DeviceName() + " adjusted the configuration: " + Join(notes, "; ");
  return ConfigStatus::kAdjusted;
}

Status AravisSource::DoStart() {
  std::unique_lock<std::mutex> lock(camera_mutex_);
  if (lost_ || control_lost_->load()) {
    lost_ = true;
    lock.unlock();
    Status status = LostStatus("it stopped answering before streaming started");
    SetError(status);
    return status;
  }
  const StreamConfig& config = this->config();
  GErrorBox error;
  stream_ = arv_camera_create_stream(camera_, nullptr, nullptr, error.out());
  if (!stream_) {
    if (error.IsBusy())
      return Status(StatusCode::kBusy, "Aravis camera " + DeviceName() + " refused to stream (" + error.message() +
                                           "); another application controls it: close it and retry");
    return Status(StatusCode::kIoError,
                  "cannot create a stream for Aravis camera " + DeviceName() + ": " + error.message());
  }
  guint payload = arv_camera_get_payload(camera_, error.out());
  if (error || payload == 0) {
    g_clear_object(&stream_);
    return Status(StatusCode::kIoError, "Aravis camera " + DeviceName() + " reports no payload size: " + error.message());
  }
  if (ARV_IS_GV_STREAM(stream_)) {
    // Room for a few frames in the kernel, so that packets survive while this
    // machine is busy; the kernel caps it at net.core.rmem_max.
    g_object_set(stream_, "socket-buffer", ARV_GV_STREAM_SOCKET_BUFFER_FIXED, "socket-buffer-size",
                 static_cast<gint>(std::min<guint64>(4ull * payload, 64ull << 20)), nullptr);
  }
  payload_size_ = payload;
  for (int i = 0; i < config.buffer_count; ++i) arv_stream_push_buffer(stream_, arv_buffer_new_allocate(payload));
  pool_ = BufferPool::Create(config.buffer_count);
  queue_ = std::make_unique<FrameQueue>(static_cast<size_t>(config.buffer_count));
  sequence_ = 0;
  stop_worker_ = false;
  arv_camera_start_acquisition(camera_, error.out());
  if (error) {
    g_clear_object(&stream_);
    if (error.IsLost()) lost_ = true;
    return Status(error.IsBusy() ? StatusCode::kBusy : StatusCode::kIoError,
                  "Aravis camera " + DeviceName() + " did not start acquisition: " + error.message());
  }
  double rate = config.frame_rate;
  if (rate <= 0 && arv_camera_is_frame_rate_available(camera_, nullptr))
    rate = arv_camera_get_frame_rate(camera_, nullptr);
  int probe_after_ms = options_.probe_ms;
  if (rate > 0) probe_after_ms = std::max(probe_after_ms, static_cast<int>(3000.0 / rate));
  worker_ = std::thread(&AravisSource::StreamLoop, this, probe_after_ms);
  return Status::Ok();
}

void AravisSource::StreamLoop(int probe_after_ms) {
  using Clock = std::chrono::steady_clock;
  constexpr guint64 kPopTimeoutUs = 100000;  // bounds the reaction to Stop()
  Clock::time_point last_activity = Clock::now();
  while (!stop_worker_) {
    ArvBuffer* buffer = arv_stream_timeout_pop_buffer(stream_, kPopTimeoutUs);
    if (control_lost_->load()) {
      if (buffer) arv_stream_push_buffer(stream_, buffer);
      lost_ = true;
      queue_->Fail(LostStatus("its control channel stopped answering (Aravis reported control-lost)"));
      return;
    }
    if (buffer) {
      last_activity = Clock::now();
      Deliver(buffer);
      arv_stream_push_buffer(stream_, buffer);
      continue;
    }
    if (Clock::now() - last_activity >= std::chrono::milliseconds(probe_after_ms)) {
      if (ProbeLost()) {
        lost_ = true;
        queue_->Fail(LostStatus("no frame for " + std::to_string(probe_after_ms) +
                                " ms and the device no longer answers register reads"));
        return;
      }
      last_activity = Clock::now();  // alive but idle (trigger mode, long exposure)
    }
  }
}

void AravisSource::Deliver(ArvBuffer* buffer) {
  if (arv_buffer_get_status(buffer) != ARV_BUFFER_STATUS_SUCCESS) {
    ++errors_;  // incomplete: missing packets, timeout, size mismatch
    return;
  }
  size_t size = 0;
  const void* data = arv_buffer_get_image_data(buffer, &size);
  const FormatMapping* mapping = FindMapping(arv_buffer_get_image_pixel_format(buffer));
  int width = arv_buffer_get_image_width(buffer);
  int height = arv_buffer_get_image_height(buffer);
  gint padding_x = 0, padding_y = 0;
  arv_buffer_get_image_padding(buffer, &padding_x, &padding_y);
  if (!data || !mapping || width <= 0 || height <= 0) {
    ++errors_;
    return;
  }
  size_t row_bytes = static_cast<size_t>(width) * CV_ELEM_SIZE(mapping->src_type);
  size_t step = row_bytes + static_cast<size_t>(std::max(0, padding_x));
  size_t needed = static_cast<size_t>(height - 1) * step + row_bytes;
  // A complete (SUCCESS) buffer may report a received size of 0: Aravis' fake
  // camera does so when a custom fill pattern is installed. The image must then
  // still fit the memory allocated for the buffer.
  if (needed > payload_size_ || (size != 0 && needed > size)) {
    ++errors_;
    return;
  }
  uint64_t sequence = sequence_++;
  cv::Mat pooled;
  std::shared_ptr<void> lease;
  if (!pool_->Acquire(height, width, mapping->dst_type, &pooled, &lease)) {
    ++dropped_;  // the app still holds every pooled buffer
    return;
  }
  const cv::Mat wire(height, width, mapping->src_type, const_cast<void*>(data), step);
  const uchar* pooled_data = pooled.data;
  // The one full-frame copy: conversion straight into the pooled buffer.
  if (mapping->cvt_code < 0) wire.copyTo(pooled);
  else cv::cvtColor(wire, pooled, mapping->cvt_code);
  VS_CHECK(pooled.data == pooled_data);

  Frame frame;
  frame.image = pooled;
  frame.lease = std::move(lease);
  frame.sequence = sequence;
  guint64 timestamp = arv_buffer_get_timestamp(buffer);
  if (timestamp == 0) timestamp = arv_buffer_get_system_timestamp(buffer);
  frame.timestamp_ns = static_cast<int64_t>(timestamp);
  frame.source_format = mapping->format;
  frame.copies = 1;
  if (!queue_->Push(std::move(frame))) ++dropped_;
}

bool AravisSource::ProbeLost() {
  std::lock_guard<std::mutex> lock(camera_mutex_);
  GErrorBox error;
  arv_device_get_integer_feature_value(arv_camera_get_device(camera_), "Width", error.out());
  return error.IsLost();
}

Status AravisSource::DoNext(Frame* frame, std::chrono::milliseconds timeout) {
  VS_CHECK(queue_ != nullptr);
  Status status = queue_->Pop(frame, timeout);
  if (status.ok()) {
    ++delivered_;
    return status;
  }
  if (status.code() == StatusCode::kTimeout)
    return Status(StatusCode::kTimeout, "no frame from Aravis camera " + DeviceName() + " within " +
                                            std::to_string(timeout.count()) +
                                            " ms; check its trigger mode, exposure time and frame rate");
  return status;
}

void AravisSource::StopStreaming() {
  stop_worker_ = true;
  if (worker_.joinable()) worker_.join();
  std::lock_guard<std::mutex> lock(camera_mutex_);
  if (stream_) {
    if (!lost_ && !control_lost_->load()) {
      GErrorBox error;
      arv_camera_stop_acquisition(camera_, error.out());
      if (error.IsLost()) lost_ = true;
    }
    // Unref also frees the ArvBuffers the stream holds.
    if (lost_ || control_lost_->load()) LostCameraReaper::Get().Release(stream_);
    else g_object_unref(stream_);
    stream_ = nullptr;
  }
}

Status AravisSource::DoStop() {
  StopStreaming();
  return Status::Ok();
}

void AravisSource::DoClose() {
  StopStreaming();
  std::lock_guard<std::mutex> lock(camera_mutex_);
  if (camera_) {
    if (control_lost_handler_) g_signal_handler_disconnect(arv_camera_get_device(camera_), control_lost_handler_);
    control_lost_handler_ = 0;
    if (lost_ || control_lost_->load()) LostCameraReaper::Get().Release(camera_);
    else g_object_unref(camera_);
    camera_ = nullptr;
  }
  queue_.reset();
  pool_.reset();
}

// ---------------------------------------------------------------------------
// Info, statistics and controls

SourceInfo AravisSource::Info() const { return info_; }

SourceStats AravisSource::Stats() const {
  SourceStats stats;
  stats.delivered = delivered_;
  stats.dropped = dropped_;
  stats.errors = errors_;
  return stats;
}

StatusOr<ControlValue> AravisSource::GetControl(ControlId id) const {
  std::lock_guard<std::mutex> lock(camera_mutex_);
  if (!camera_)
    return Status(StatusCode::kFailedPrecondition,
                  std::string("control ") + ControlName(id) + " read while Aravis camera " + DeviceName() +
                      " is not open; Open() it first");
  if (lost_ || control_lost_->load()) return LostStatus(std::string("cannot read ") + ControlName(id));
  auto unsupported = [&]() {
    return Status(StatusCode::kUnsupported, std::string("Aravis camera ") + DeviceName() + " has no " +
                                                ControlName(id) + " control");
  };
  GErrorBox error;
  ControlValue value;
  switch (id) {
    case ControlId::kExposureUs:
      if (!arv_camera_is_exposure_time_available(camera_, nullptr)) return unsupported();
      value = arv_camera_get_exposure_time(camera_, error.out());
      break;
    case ControlId::kAutoExposure:
      if (!arv_camera_is_exposure_auto_available(camera_, nullptr)) return unsupported();
      value = arv_camera_get_exposure_time_auto(camera_, error.out()) != ARV_AUTO_OFF;
      break;
    case ControlId::kGainDb:
      // Aravis uses SFNC Gain (dB) where the camera has it, else the vendor's raw gain.
      if (!arv_camera_is_gain_available(camera_, nullptr)) return unsupported();
      value = arv_camera_get_gain(camera_, error.out());
      break;
    case ControlId::kAutoWhiteBalance: {
      if (!arv_camera_is_feature_available(camera_, kWhiteBalanceAutoFeature, nullptr)) return unsupported();
      const char* mode = arv_camera_get_string(camera_, kWhiteBalanceAutoFeature, error.out());
      value = mode != nullptr && std::string(mode) != "Off";
      break;
    }
    case ControlId::kFrameRate:
      if (!arv_camera_is_frame_rate_available(camera_, nullptr)) return unsupported();
      value = arv_camera_get_frame_rate(camera_, error.out());
      break;
    case ControlId::kPixelFormat: {
      const FormatMapping* m = FindMapping(arv_camera_get_pixel_format(camera_, error.out()));
      if (!error && !m) {
        const char* name = arv_camera_get_pixel_format_as_string(camera_, nullptr);
        value = std::string(name ? name : "unknown");
      } else {
        value = std::string(m ? PixelFormatName(m->format) : "unknown");
      }
      break;
    }
    case ControlId::kWidth:
    case ControlId::kHeight: {
      int x = 0, y = 0, w = 0, h = 0;
      arv_camera_get_region(camera_, &x, &y, &w, &h, error.out());
      value = static_cast<int64_t>(id == ControlId::kWidth ? w : h);
      break;
    }
    // SFNC has no lens focus and no colour temperature feature.
    case ControlId::kFocus:
    case ControlId::kAutoFocus:
    case ControlId::kWhiteBalanceK:
      return unsupported();
  }
  if (error) {
    if (error.IsLost())
      return Status(StatusCode::kDeviceLost, "Aravis camera " + DeviceName() + " did not answer reading " +
                                                 ControlName(id) + ": " + error.message() + "; check its link");
    return Status(StatusCode::kIoError, "Aravis camera " + DeviceName() + " failed reading " + ControlName(id) +
                                            ": " + error.message());
  }
  return value;
}

std::vector<ControlInfo> AravisSource::ListControls() const {
  std::vector<ControlInfo> controls;
  bool streaming = state() == SourceState::kStreaming;
  for (ControlId id : {ControlId::kExposureUs, ControlId::kAutoExposure, ControlId::kGainDb,
                       ControlId::kAutoWhiteBalance, ControlId::kFrameRate, ControlId::kPixelFormat,
                       ControlId::kWidth, ControlId::kHeight}) {
    StatusOr<ControlValue> current = GetControl(id);
    if (!current.ok()) continue;
    ControlInfo info{id, *current, *current, *current, false};
    std::lock_guard<std::mutex> lock(camera_mutex_);
    if (!camera_) break;
    double min = 0, max = 0;
    int imin = 0, imax = 0;
    switch (id) {
      case ControlId::kExposureUs:
        arv_camera_get_exposure_time_bounds(camera_, &min, &max, nullptr);
        info.min = min;
        info.max = max;
        break;
      case ControlId::kGainDb:
        arv_camera_get_gain_bounds(camera_, &min, &max, nullptr);
        info.min = min;
        info.max = max;
        break;
      case ControlId::kFrameRate:
        arv_camera_get_frame_rate_bounds(camera_, &min, &max, nullptr);
        info.min = min;
        info.max = max;
        break;
      case ControlId::kAutoExposure:
      case ControlId::kAutoWhiteBalance:
        info.min = false;
        info.max = true;
        break;
      case ControlId::kWidth:
        arv_camera_get_width_bounds(camera_, &imin, &imax, nullptr);
        info.min = int64_t{imin};
        info.max = int64_t{imax};
        info.read_only = streaming;
        break;
      case ControlId::kHeight:
        arv_camera_get_height_bounds(camera_, &imin, &imax, nullptr);
        info.min = int64_t{imin};
        info.max = int64_t{imax};
        info.read_only = streaming;
        break;
      default:
        info.read_only = streaming;
        break;
    }
    controls.push_back(info);
  }
  return controls;
}

Status AravisSource::DoSetControl(ControlId id, const ControlValue& value) {
  if ((id == ControlId::kPixelFormat || id == ControlId::kWidth || id == ControlId::kHeight) &&
      state() == SourceState::kStreaming)
    return Status(StatusCode::kBusy, std::string("cannot change ") + ControlName(id) + " of Aravis camera " +
                                         DeviceName() + " while it streams; Stop() it first");
  std::unique_lock<std::mutex> lock(camera_mutex_);
  if (!camera_)
    return Status(StatusCode::kFailedPrecondition,
                  std::string("control ") + ControlName(id) + " set while the camera is not open");
  const std::string what = std::string(ControlName(id)) + "=" + ControlValueToString(value);
  if (lost_ || control_lost_->load()) return LostStatus("cannot set " + what);
  auto wrong_type = [&](const char* expected) {
    return Status(StatusCode::kInvalidArgument, std::string("control ") + ControlName(id) + " takes " + expected +
                                                    ", not '" + ControlValueToString(value) + "'");
  };
  auto unsupported = [&]() {
    return Status(StatusCode::kUnsupported, std::string("Aravis camera ") + DeviceName() + " has no " +
                                                ControlName(id) + " control");
  };
  GErrorBox error;
  switch (id) {
    case ControlId::kExposureUs: {
      std::optional<double> us = AsDouble(value);
      if (!us) return wrong_type("microseconds (a number)");
      if (!arv_camera_is_exposure_time_available(camera_, nullptr)) return unsupported();
      // A manual value implies manual mode, so that it stays put.
      if (arv_camera_is_exposure_auto_available(camera_, nullptr))
        arv_camera_set_exposure_time_auto(camera_, ARV_AUTO_OFF, error.out());
      if (!error) arv_camera_set_exposure_time(camera_, *us, error.out());
      break;
    }
    case ControlId::kAutoExposure: {
      std::optional<bool> on = AsBool(value);
      if (!on) return wrong_type("true or false");
      if (!arv_camera_is_exposure_auto_available(camera_, nullptr)) return unsupported();
      arv_camera_set_exposure_time_auto(camera_, *on ? ARV_AUTO_CONTINUOUS : ARV_AUTO_OFF, error.out());
      break;
    }
    case ControlId::kGainDb: {
      std::optional<double> gain = AsDouble(value);
      if (!gain) return wrong_type("a number");
      if (!arv_camera_is_gain_available(camera_, nullptr)) return unsupported();
      if (arv_camera_is_gain_auto_available(camera_, nullptr))
        arv_camera_set_gain_auto(camera_, ARV_AUTO_OFF, error.out());
      if (!error) arv_camera_set_gain(camera_, *gain, error.out());
      break;
    }
    case ControlId::kAutoWhiteBalance: {
      std::optional<bool> on = AsBool(value);
      if (!on) return wrong_type("true or false");
      if (!arv_camera_is_feature_available(camera_, kWhiteBalanceAutoFeature, nullptr)) return unsupported();
      arv_camera_set_string(camera_, kWhiteBalanceAutoFeature, *on ? "Continuous" : "Off", error.out());
      break;
    }
    case ControlId::kFrameRate: {
      std::optional<double> rate = AsDouble(value);
      if (!rate || *rate <= 0) return wrong_type("frames per second (a positive number)");
      if (!arv_camera_is_frame_rate_available(camera_, nullptr)) return unsupported();
      arv_camera_set_frame_rate(camera_, *rate, error.out());
      break;
    }
    case ControlId::kPixelFormat: {
      const std::string* name = std::get_if<std::string>(&value);
      if (!name) return wrong_type("a pixel format name");
      std::optional<PixelFormat> format = ParsePixelFormat(*name);
      const FormatMapping* m = format ? FindMapping(*format) : nullptr;
      if (!m)
        return Status(StatusCode::kUnsupported, "pixel format '" + *name +
                                                    "' is not one the Aravis backend converts; use Mono8, Mono16, "
                                                    "RGB8, BGR8, YUYV or an 8-bit Bayer format");
      guint n_formats = 0;
      gint64* offered = arv_camera_dup_available_pixel_formats(camera_, &n_formats, nullptr);
      bool is_offered = std::find(offered, offered + n_formats, static_cast<gint64>(m->arv)) != offered + n_formats;
      g_free(offered);
      if (!is_offered)
        return Status(StatusCode::kUnsupported, "Aravis camera " + DeviceName() + " does not offer pixel format " +
                                                    *name + "; ListControls() and `viewsphere cameras` show what it offers");
      arv_camera_set_pixel_format(camera_, m->arv, error.out());
      break;
    }
    case ControlId::kWidth:
    case ControlId::kHeight: {
      std::optional<int64_t> pixels = AsInt(value);
      if (!pixels || *pixels <= 0) return wrong_type("a positive number of pixels");
      arv_camera_set_integer(camera_, id == ControlId::kWidth ? "Width" : "Height", *pixels, error.out());
      break;
    }
    case ControlId::kFocus:
    case ControlId::kAutoFocus:
    case ControlId::kWhiteBalanceK:
      return unsupported();
  }
  if (!error) return Status::Ok();
  if (error.IsLost()) {
    lost_ = true;
    lock.unlock();
    Status status = LostStatus("it did not answer setting " + what + " (" + error.message() + ")");
    SetError(status);
    return status;
  }
  return Status(StatusCode::kInvalidArgument,
                "Aravis camera " + DeviceName() + " refused " + what + ": " + error.message() +
                    "; `viewsphere cameras` and ListControls() show the valid ranges");
}

// ---------------------------------------------------------------------------
// Backend registration

Backend MakeAravisBackend() {
  Backend backend;
  backend.scheme = "aravis";
  backend.description =
      "GenICam GigE Vision / USB3 Vision cameras via Aravis 0.8 (aravis:<device-id>[?key=value&...], keys "
      "packet_size=<bytes>, interface=GigEVision|USB3Vision|Fake, address=<ip>|<subnet>; aravis:Fake_1 is "
      "Aravis' built-in fake camera)";
  backend.capabilities = kCapLive | kCapControls | kCapEnumerate;
  backend.built = true;
  backend.enumerate = []() -> StatusOr<std::vector<DeviceInfo>> {
    std::lock_guard<std::mutex> system_lock(AravisSystemMutex());
    arv_update_device_list();
    std::vector<DeviceInfo> devices;
    for (unsigned i = 0; i < arv_get_n_devices(); ++i) {
      auto text = [](const char* s) { return std::string(s ? s : ""); };
      DeviceInfo device;
      device.uri = "aravis:" + text(arv_get_device_id(i));
      device.name = text(arv_get_device_vendor(i)) + " " + text(arv_get_device_model(i));
      // The protocol is the interface's id: "GigEVision", "USB3Vision", "Fake".
      device.interface_name = text(arv_get_device_protocol(i));
      device.details = "serial " + text(arv_get_device_serial_nbr(i)) + ", physical id " +
                       text(arv_get_device_physical_id(i)) + ", address " + text(arv_get_device_address(i));
      devices.push_back(std::move(device));
    }
    return devices;
  };
  backend.create = [](const std::string& location) -> StatusOr<std::unique_ptr<FrameSource>> {
    StatusOr<AravisOptions> options = AravisOptions::FromLocation(location);
    if (!options.ok()) return options.status();
    return std::unique_ptr<FrameSource>(std::make_unique<AravisSource>(*options));
  };
  return backend;
}

}  // namespace viewsphere
