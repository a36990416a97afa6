#include "ui/gui/step_runner.h"

#include <unistd.h>

#include <chrono>
#include <regex>

#include "recon/sfm/colmap_runner.h"

namespace viewsphere {
namespace {

double NowS() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::string SelfExecutable() {
  char path[4096];
  const ssize_t n = ::readlink("/proc/self/exe", path, sizeof(path) - 1);
  if (n <= 0) return "viewsphere";
  return std::string(path, static_cast<size_t>(n));
}

}  // namespace

std::optional<double> ProgressFraction(const std::string& line) {
  static const std::regex kRatio(R"((\d+)\s*/\s*(\d+))");
  static const std::regex kPercent(R"((\d+(?:\.\d+)?)\s*%)");
  std::optional<double> fraction;
  for (auto it = std::sregex_iterator(line.begin(), line.end(), kRatio); it != std::sregex_iterator(); ++it) {
    const double k = std::stod((*it)[1].str()), n = std::stod((*it)[2].str());
    if (n > 0.0 && k <= n) fraction = k / n;
  }
  for (auto it = std::sregex_iterator(line.begin(), line.end(), kPercent); it != std::sregex_iterator(); ++it) {
    const double p = std::stod((*it)[1].str());
    if (p <= 100.0) fraction = p / 100.0;
  }
  return fraction;
}

StepRunner::StepRunner(std::string viewsphere_binary)
    : binary_(viewsphere_binary.empty() ? SelfExecutable() : std::move(viewsphere_binary)) {}

StepRunner::~StepRunner() {
  Cancel();
  if (worker_.joinable()) worker_.join();
}

bool StepRunner::running() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return progress_.running;
}

StepProgress StepRunner::progress() const {
  std::lock_guard<std::mutex> lock(mutex_);
  StepProgress p = progress_;
  if (p.running) p.elapsed_s = NowS() - started_at_s_;
  return p;
}

void StepRunner::Cancel() { cancel_ = true; }

Status StepRunner::Start(const std::vector<std::string>& args) {
  if (args.empty()) return Status(StatusCode::kInvalidArgument, "no step to run");
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (progress_.running)
      return Status(StatusCode::kFailedPrecondition,
                    progress_.step + " is still running: wait for it or cancel it first");
    progress_.step = args[0];
    progress_.running = true;
    progress_.last_line = "starting " + args[0];
    progress_.fraction.reset();
    progress_.elapsed_s = 0.0;
    started_at_s_ = NowS();
  }
  if (worker_.joinable()) worker_.join();
  cancel_ = false;
  worker_ = std::thread([this, args] {
    ColmapRunnerOptions options;
    options.binary = binary_;
    options.program_name = "viewsphere";
    options.timeout = std::chrono::hours(12);
    options.cancel_requested = [this] { return cancel_.load(); };
    options.on_line = [this](const std::string& line) {
      std::lock_guard<std::mutex> lock(mutex_);
      progress_.last_line = line;
      if (std::optional<double> f = ProgressFraction(line)) progress_.fraction = f;
    };
    StatusOr<ColmapRunResult> result = ColmapRunner(options).Run(args);
    Status outcome = result.ok() ? Status::Ok() : result.status();
    std::lock_guard<std::mutex> lock(mutex_);
    progress_.running = false;
    progress_.elapsed_s = NowS() - started_at_s_;
    progress_.outcome = outcome;
    ++progress_.finished;
  });
  return Status::Ok();
}

Status StepRunner::Wait() {
  if (worker_.joinable()) worker_.join();
  std::lock_guard<std::mutex> lock(mutex_);
  return progress_.outcome.value_or(Status::Ok());
}

}  // namespace viewsphere
