// For targets whose parser reads a path: the input written to a per-process temporary file with
// the suffix that selects the format, removed again after each run.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

#include <unistd.h>

namespace hivt::fuzz {

class TempInputFile {
 public:
  TempInputFile(const uint8_t* data, size_t size, const std::string& suffix)
      : path_(std::filesystem::temp_directory_path() /
              ("hivt_fuzz_" + std::to_string(getpid()) + suffix)) {
    std::ofstream(path_, std::ios::binary)
        .write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  ~TempInputFile() {
    std::error_code ignored;
    std::filesystem::remove(path_, ignored);
  }
  TempInputFile(const TempInputFile&) = delete;
  TempInputFile& operator=(const TempInputFile&) = delete;

  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

}  // namespace hivt::fuzz
