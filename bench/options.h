#pragma once
// Command-line options of the benchmarks: "--name value" pairs over defaults.

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>

namespace shellnewton::bench {

/// Returns `defaults` with the values given on the command line; exits with
/// status 1 on an unknown option or a missing value, or when the output
/// folder (option "out", created if missing) cannot be written, so that no
/// result is computed only to be lost.
inline std::map<std::string, std::string> parse_options(int argc, char** argv,
                                                        std::map<std::string, std::string> defaults) {
  for (int i = 1; i < argc; i += 2) {
    const std::string flag = argv[i];
    if (flag.rfind("--", 0) != 0 || !defaults.count(flag.substr(2)) || i + 1 >= argc) {
      std::fprintf(stderr, "%s: unknown option or missing value: %s\n", argv[0], flag.c_str());
      std::exit(1);
    }
    defaults[flag.substr(2)] = argv[i + 1];
  }
  if (defaults.count("out")) {
    const std::filesystem::path out = defaults["out"], probe = out / ".bench_write_test";
    std::error_code ec;
    std::filesystem::create_directories(out, ec);
    if (!std::ofstream(probe)) {
      std::fprintf(stderr, "%s: cannot write to the output folder %s\n", argv[0], out.c_str());
      std::exit(1);
    }
    std::filesystem::remove(probe, ec);
  }
  return defaults;
}

}  // namespace shellnewton::bench
