// The last line of defence of the executable: an exception that escapes a
// subcommand becomes a message and an exit code instead of std::terminate
// (an abort with a core dump and no word of what happened). Sessions are
// journaled shot by shot, so what was saved before stays saved.
#pragma once

#include <cstdio>
#include <exception>
#include <functional>
#include <new>
#include <string>
#include <typeinfo>

namespace viewsphere {

// Exit code of a run that ended in an unexpected exception (sysexits' EX_SOFTWARE).
inline constexpr int kExitInternalError = 70;

// Runs `body` and returns its exit code; an exception escaping it is printed
// to stderr as "viewsphere: ..." and returns kExitInternalError.
inline int RunGuarded(const std::function<int()>& body) {
  const char* const kKept =
      "; shots saved before this are kept (continue a session with `viewsphere resume DIR`); "
      "please report this with the command line";
  try {
    return body();
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "viewsphere: out of memory%s\n", kKept);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "viewsphere: internal error (%s: %s)%s\n", typeid(e).name(), e.what(), kKept);
  } catch (...) {
    std::fprintf(stderr, "viewsphere: internal error (an exception of unknown type)%s\n", kKept);
  }
  return kExitInternalError;
}

}  // namespace viewsphere
