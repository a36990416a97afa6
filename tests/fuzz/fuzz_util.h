// Helpers of the libFuzzer harnesses: a scratch folder per process under
// /dev/shm for the parsers that read files (so runs in parallel, and the
// replay tests beside a running fuzzer, never share one), and writing bytes.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

namespace viewsphere::fuzz {

// /dev/shm/viewsphere-fuzz-<name>-<pid>/, created on first use, removed at exit.
inline const std::string& ScratchDir(const char* name) {
  static const std::string dir = [name] {
    std::string base = std::filesystem::is_directory("/dev/shm") ? "/dev/shm" : "/tmp";
    std::string d = base + "/viewsphere-fuzz-" + name + "-" + std::to_string(::getpid());
    std::filesystem::remove_all(d);
    std::filesystem::create_directories(d);
    static std::string to_remove;
    to_remove = d;
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(to_remove, ec);
    });
    return d;
  }();
  return dir;
}

// Writes `size` bytes to `path` (replacing it); aborts when it cannot, so a
// harness never parses a stale file.
inline void WriteBytes(const std::string& path, const uint8_t* data, size_t size) {
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) {
    std::perror(path.c_str());
    std::abort();
  }
  if (size > 0 && std::fwrite(data, 1, size, f) != size) {
    std::perror(path.c_str());
    std::abort();
  }
  if (std::fclose(f) != 0) std::abort();
}
inline void WriteBytes(const std::string& path, const std::string& text) {
  WriteBytes(path, reinterpret_cast<const uint8_t*>(text.data()), text.size());
}

}  // namespace viewsphere::fuzz
