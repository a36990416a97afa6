// Terminal helpers shared by the commands that run a camera loop (record,
// capture, replay, resume, demo): stop signals and single-key input.
#pragma once

#include <termios.h>

#include <csignal>

#include "capture/session_recorder.h"

namespace viewsphere {

// Installs SIGINT/SIGTERM handlers for its lifetime (SA_RESTART: a save in
// progress is not interrupted by EINTR); Requested() turns true on a signal.
class StopSignals {
 public:
  StopSignals();
  ~StopSignals();
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;
  static bool Requested();

 private:
  struct sigaction old_int_ {};
  struct sigaction old_term_ {};
};

// Reads single key presses from stdin without waiting for enter: a terminal
// is switched to non-canonical, no-echo mode (signals still work) and
// restored afterwards; a pipe is read as it is.
class KeyReader {
 public:
  KeyReader();
  ~KeyReader();
  KeyReader(const KeyReader&) = delete;
  KeyReader& operator=(const KeyReader&) = delete;
  // Space/enter: shoot, q or the end of a pipe: quit; never blocks.
  RecordKey Poll();

 private:
  termios saved_{};
  bool restore_ = false;
  bool ended_ = false;
};

}  // namespace viewsphere
