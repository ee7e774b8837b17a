// A fresh folder under $TMPDIR (or /tmp) for a benchmark's files, removed with its contents when
// the TempDir goes out of scope.
#ifndef CLOUDGI_BENCH_TEMP_DIR_H_
#define CLOUDGI_BENCH_TEMP_DIR_H_

#include <stdlib.h>

#include <cstdlib>
#include <filesystem>
#include <string>
#include <system_error>
#include <utility>

#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"

namespace cloudgi::bench {

class TempDir {
 public:
  // `prefix`: the folder name's start ("bench_tiles" -> bench_tiles.XXXXXX).
  static absl::StatusOr<TempDir> Make(absl::string_view prefix) {
    const char* tmp = std::getenv("TMPDIR");
    std::string pattern = (std::filesystem::path(tmp != nullptr && *tmp ? tmp : "/tmp") /
                           absl::StrCat(prefix, ".XXXXXX"))
                              .string();
    if (mkdtemp(pattern.data()) == nullptr) {
      return absl::InternalError(absl::StrCat("mkdtemp ", pattern, " failed"));
    }
    return TempDir(pattern);
  }
  TempDir(TempDir&& other) noexcept : path_(std::exchange(other.path_, "")) {}
  TempDir& operator=(TempDir&&) = delete;
  ~TempDir() {
    std::error_code ec;
    if (!path_.empty()) std::filesystem::remove_all(path_, ec);
  }
  const std::string& path() const { return path_; }
  std::string Sub(const std::string& name) const {
    return (std::filesystem::path(path_) / name).string();
  }

 private:
  explicit TempDir(std::string path) : path_(std::move(path)) {}
  std::string path_;
};

}  // namespace cloudgi::bench

#endif  // CLOUDGI_BENCH_TEMP_DIR_H_
