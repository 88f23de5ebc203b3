#pragma once
// What the libFuzzer targets share: the readers take file names, so each
// input is written to a scratch file of this process first.

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

namespace shellnewton::fuzz {

/// A scratch file name with `extension`, in /dev/shm when there is one (no disk I/O).
inline std::string scratch_path(const std::string& extension) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::path dir = fs::is_directory("/dev/shm", ec) ? fs::path("/dev/shm") : fs::temp_directory_path();
  return (dir / ("shellnewton-fuzz-" + std::to_string(::getpid()) + extension)).string();
}

inline void write_scratch(const std::string& path, const std::uint8_t* data, std::size_t size) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  out.close();
  if (!out) {
    std::fprintf(stderr, "cannot write the scratch file %s\n", path.c_str());
    std::abort();
  }
}

/// Anything but the library's InputError is a finding: libFuzzer reports an abort.
[[noreturn]] inline void finding(const char* what) {
  std::fprintf(stderr, "finding: an exception other than InputError: %s\n", what);
  std::abort();
}

}  // namespace shellnewton::fuzz
