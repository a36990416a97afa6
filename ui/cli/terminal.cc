#include "ui/cli/terminal.h"

#include <poll.h>
#include <signal.h>
#include <unistd.h>

namespace viewsphere {
namespace {

// Set by SIGINT/SIGTERM; the loops finish the current save and stop.
volatile std::sig_atomic_t g_stop_signal = 0;

extern "C" void OnStopSignal(int signal_number) { g_stop_signal = signal_number; }

}  // namespace

StopSignals::StopSignals() {
  g_stop_signal = 0;
  struct sigaction action {};
  action.sa_handler = OnStopSignal;
  sigemptyset(&action.sa_mask);
  action.sa_flags = SA_RESTART;
  sigaction(SIGINT, &action, &old_int_);
  sigaction(SIGTERM, &action, &old_term_);
}

StopSignals::~StopSignals() {
  sigaction(SIGINT, &old_int_, nullptr);
  sigaction(SIGTERM, &old_term_, nullptr);
}

bool StopSignals::Requested() { return g_stop_signal != 0; }

KeyReader::KeyReader() {
  if (::isatty(STDIN_FILENO) && ::tcgetattr(STDIN_FILENO, &saved_) == 0) {
    termios raw = saved_;
    raw.c_lflag &= static_cast<tcflag_t>(~(ICANON | ECHO));
    raw.c_cc[VMIN] = 0;
    raw.c_cc[VTIME] = 0;
    restore_ = ::tcsetattr(STDIN_FILENO, TCSANOW, &raw) == 0;
  }
}

KeyReader::~KeyReader() {
  if (restore_) ::tcsetattr(STDIN_FILENO, TCSANOW, &saved_);
}

RecordKey KeyReader::Poll() {
  if (ended_) return RecordKey::kQuit;
  pollfd fd{STDIN_FILENO, POLLIN, 0};
  if (::poll(&fd, 1, 0) <= 0) return RecordKey::kNone;
  char c = 0;
  ssize_t n = ::read(STDIN_FILENO, &c, 1);
  if (n == 0) {
    ended_ = true;  // no more keys can come
    return RecordKey::kQuit;
  }
  if (n < 0) return RecordKey::kNone;
  if (c == ' ' || c == '\n' || c == '\r') return RecordKey::kShoot;
  if (c == 'q' || c == 'Q') return RecordKey::kQuit;
  return RecordKey::kNone;
}

}  // namespace viewsphere
