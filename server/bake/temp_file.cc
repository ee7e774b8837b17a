#include "server/bake/temp_file.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <string>
#include <utility>

#include "absl/strings/str_cat.h"

namespace cloudgi {

absl::StatusOr<TempFile> TempFile::Create(absl::string_view what) {
  const char* env = std::getenv("TMPDIR");
  std::string path = absl::StrCat(env && *env ? env : "/tmp", "/cloudgi-XXXXXX");
  TempFile f;
  f.fd_ = mkstemp(path.data());
  if (f.fd_ < 0) {
    return absl::ResourceExhaustedError(absl::StrCat(what, ": cannot create a temporary file in ",
                                                     path, ": ", std::strerror(errno)));
  }
  unlink(path.c_str());  // gone when closed, whatever happens to the bake
  f.what_ = std::string(what);
  return f;
}

TempFile::TempFile(TempFile&& other) noexcept { *this = std::move(other); }

TempFile& TempFile::operator=(TempFile&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) close(fd_);
    fd_ = std::exchange(other.fd_, -1);
    what_ = std::move(other.what_);
  }
  return *this;
}

TempFile::~TempFile() {
  if (fd_ >= 0) close(fd_);
}

absl::Status TempFile::Write(int64_t offset, const void* data, size_t bytes) const {
  if (pwrite(fd_, data, bytes, static_cast<off_t>(offset)) != static_cast<ssize_t>(bytes)) {
    return absl::ResourceExhaustedError(absl::StrCat(
        what_, ": writing the temporary file failed (disk full?): ", std::strerror(errno)));
  }
  return absl::OkStatus();
}

absl::Status TempFile::Read(int64_t offset, void* data, size_t bytes) const {
  if (pread(fd_, data, bytes, static_cast<off_t>(offset)) != static_cast<ssize_t>(bytes)) {
    return absl::InternalError(
        absl::StrCat(what_, ": reading the temporary file failed: ", std::strerror(errno)));
  }
  return absl::OkStatus();
}

absl::StatusOr<FileView> TempFile::Map(size_t bytes) const {
  FileView view;
  if (bytes == 0) return view;
  void* at = mmap(nullptr, bytes, PROT_READ, MAP_SHARED, fd_, 0);
  if (at == MAP_FAILED) {
    return absl::ResourceExhaustedError(absl::StrCat(
        what_, ": mapping ", bytes, " bytes of the temporary file failed: ", std::strerror(errno)));
  }
  view.data_ = at;
  view.size_ = bytes;
  return view;
}

FileView::FileView(FileView&& other) noexcept { *this = std::move(other); }

FileView& FileView::operator=(FileView&& other) noexcept {
  if (this != &other) {
    if (data_) munmap(data_, size_);
    data_ = std::exchange(other.data_, nullptr);
    size_ = std::exchange(other.size_, 0);
  }
  return *this;
}

FileView::~FileView() {
  if (data_) munmap(data_, size_);
}

}  // namespace cloudgi
