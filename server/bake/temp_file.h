// An unlinked temporary file for what a bake holds but need not keep resident (sun shadow
// caches over the budget, finished lightmaps): its pages are the kernel's page cache, which the
// kernel can write out and drop, not the bake's resident memory. Gone when closed, however the
// bake ends.
#ifndef CLOUDGI_SERVER_BAKE_TEMP_FILE_H_
#define CLOUDGI_SERVER_BAKE_TEMP_FILE_H_

#include <cstddef>
#include <cstdint>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace cloudgi {

// A read-only mapping of a file's first bytes, unmapped when it goes. Its pages are the page
// cache's: they count in the process's resident memory only while mapped and touched.
class FileView {
 public:
  FileView() = default;
  FileView(FileView&& other) noexcept;
  FileView& operator=(FileView&& other) noexcept;
  FileView(const FileView&) = delete;
  FileView& operator=(const FileView&) = delete;
  ~FileView();

  const char* data() const { return static_cast<const char*>(data_); }
  size_t size() const { return size_; }

 private:
  friend class TempFile;
  void* data_ = nullptr;
  size_t size_ = 0;
};

class TempFile {
 public:
  // Under $TMPDIR (else /tmp); `what` names the user in errors ("sun shadow cache").
  static absl::StatusOr<TempFile> Create(absl::string_view what);
  TempFile() = default;
  TempFile(TempFile&& other) noexcept;
  TempFile& operator=(TempFile&& other) noexcept;
  TempFile(const TempFile&) = delete;
  TempFile& operator=(const TempFile&) = delete;
  ~TempFile();

  bool open() const { return fd_ >= 0; }
  // `bytes` at byte `offset`; a failed write is RESOURCE_EXHAUSTED (most likely a full disk).
  absl::Status Write(int64_t offset, const void* data, size_t bytes) const;
  absl::Status Read(int64_t offset, void* data, size_t bytes) const;
  // The file's first `bytes` (all written before), mapped read-only; 0 bytes map nothing.
  absl::StatusOr<FileView> Map(size_t bytes) const;

 private:
  int fd_ = -1;
  std::string what_;
};

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_TEMP_FILE_H_
