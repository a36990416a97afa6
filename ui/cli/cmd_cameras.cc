// `viewsphere cameras [--json]`: every frame-source backend in the registry
// (built or not, with its capabilities) and the devices each one finds, with
// the interface each was found on where the backend has several (Aravis:
// GigEVision, USB3Vision, Fake; JSON "interface", null for the others).
// Exits 0 even when no camera is found: finding none is an answer.
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "ui/cli/commands.h"

namespace viewsphere {

namespace {

struct BackendSurvey {
  std::vector<DeviceInfo> devices;
  std::optional<std::string> error;  // enumeration failed, or not built
  std::string note;                  // why there is no listing (replay backends)
};

std::string LocationHint(const std::string& scheme) {
  if (scheme == "folder") return "<dir>";
  if (scheme == "video") return "<file>";
  return "<location>";
}

BackendSurvey Survey(const Backend& backend) {
  BackendSurvey survey;
  if (!backend.built) {
    survey.error = "not built into this viewsphere; rebuild with its library installed";
    return survey;
  }
  if (!(backend.capabilities & kCapEnumerate) || !backend.enumerate) {
    survey.note = std::string(backend.capabilities & kCapReplay ? "replay" : "no device listing") + ": pass " +
                  backend.scheme + ":" + LocationHint(backend.scheme);
    return survey;
  }
  StatusOr<std::vector<DeviceInfo>> devices = backend.enumerate();
  if (devices.ok()) survey.devices = std::move(*devices);
  else survey.error = devices.status().ToString();
  return survey;
}

std::vector<std::string> SplitCapabilities(uint32_t capabilities) {
  std::vector<std::string> names;
  const std::string joined = CapabilityNames(capabilities);
  size_t begin = 0;
  while (begin < joined.size()) {
    size_t end = joined.find(',', begin);
    if (end == std::string::npos) end = joined.size();
    names.push_back(joined.substr(begin, end - begin));
    begin = end + 1;
  }
  return names;
}

void PrintText(const Backend& backend, const BackendSurvey& survey) {
  std::printf("%-10s %-9s %s\n", backend.scheme.c_str(), backend.built ? "built" : "not built",
              CapabilityNames(backend.capabilities).c_str());
  if (!backend.description.empty()) std::printf("  %s\n", backend.description.c_str());
  if (survey.error) {
    std::printf("  error: %s\n", survey.error->c_str());
  } else if (!survey.note.empty()) {
    std::printf("  %s\n", survey.note.c_str());
  } else if (survey.devices.empty()) {
    std::printf("  none found\n");
  } else {
    for (const DeviceInfo& device : survey.devices) {
      std::string details = device.interface_name.empty() ? "" : "interface " + device.interface_name;
      if (!device.details.empty()) details += (details.empty() ? "" : ", ") + device.details;
      std::printf("  %-28s %s%s%s\n", device.uri.c_str(), device.name.c_str(), details.empty() ? "" : "  ",
                  details.c_str());
    }
  }
  std::fflush(stdout);  // one backend at a time: enumeration can take a moment
}

nlohmann::ordered_json ToJson(const Backend& backend, const BackendSurvey& survey) {
  nlohmann::ordered_json devices = nlohmann::ordered_json::array();
  for (const DeviceInfo& device : survey.devices)
    devices.push_back({{"uri", device.uri},
                       {"name", device.name},
                       {"interface", device.interface_name.empty() ? nlohmann::ordered_json(nullptr)
                                                                   : nlohmann::ordered_json(device.interface_name)},
                       {"details", device.details}});
  nlohmann::ordered_json entry = {
      {"scheme", backend.scheme},
      {"description", backend.description},
      {"built", backend.built},
      {"capabilities", SplitCapabilities(backend.capabilities)},
      {"devices", devices},
      {"error", survey.error ? nlohmann::ordered_json(*survey.error) : nlohmann::ordered_json(nullptr)},
  };
  if (!survey.note.empty()) entry["note"] = survey.note;
  return entry;
}

}  // namespace

void AddCamerasCommand(CLI::App* app, CommandContext* context) {
  CLI::App* cmd = app->add_subcommand("cameras", "List the frame-source backends and the cameras each one finds");
  auto json = std::make_shared<bool>(false);
  cmd->add_flag("--json", *json, "Print one JSON object {\"backends\": [...]} instead of text");
  cmd->callback([context, json] {
    nlohmann::ordered_json backends = nlohmann::ordered_json::array();
    for (const Backend& backend : context->registry.backends()) {
      const BackendSurvey survey = Survey(backend);
      if (*json) backends.push_back(ToJson(backend, survey));
      else PrintText(backend, survey);
    }
    if (*json) std::printf("%s\n", nlohmann::ordered_json{{"backends", backends}}.dump(2).c_str());
    context->exit_code = 0;
  });
}

}  // namespace viewsphere
