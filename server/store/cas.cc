#include "server/store/cas.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"

namespace cloudgi {
namespace {

absl::Status ErrnoError(absl::string_view what, absl::string_view path) {
  const int err = errno;
  std::string msg = absl::StrCat(what, " '", path, "': ", std::strerror(err));
  if (err == ENOSPC || err == EDQUOT) return absl::ResourceExhaustedError(msg);
  if (err == ENOENT) return absl::NotFoundError(msg);
  return absl::InternalError(msg);
}

absl::Status WriteAllFd(int fd, absl::string_view data, absl::string_view path) {
  while (!data.empty()) {
    const ssize_t n = ::write(fd, data.data(), data.size());
    if (n < 0) {
      if (errno == EINTR) continue;
      return ErrnoError("write", path);
    }
    data.remove_prefix(static_cast<size_t>(n));
  }
  return absl::OkStatus();
}

absl::Status MakeDirs(const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return absl::InternalError(absl::StrCat("create directory '", dir, "': ", ec.message()));
  return absl::OkStatus();
}

// A unique temp file in `dir`, opened for writing.
absl::StatusOr<std::pair<std::string, int>> MakeTemp(const std::string& dir) {
  std::string path = dir + "/tmp.XXXXXX";
  const int fd = ::mkostemp(path.data(), O_CLOEXEC);
  if (fd < 0) return ErrnoError("create temp file", path);
  return std::make_pair(path, fd);
}

absl::Status SyncAndClose(int fd, const std::string& path) {
  if (::fsync(fd) != 0) {
    absl::Status st = ErrnoError("fsync", path);
    ::close(fd);
    return st;
  }
  if (::close(fd) != 0) return ErrnoError("close", path);
  return absl::OkStatus();
}

}  // namespace

absl::Status FsyncDir(const std::string& dir) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return ErrnoError("open directory", dir);
  const int rc = ::fsync(fd);
  ::close(fd);
  if (rc != 0) return ErrnoError("fsync directory", dir);
  return absl::OkStatus();
}

absl::Status WriteFileAtomic(const std::string& path, absl::string_view bytes) {
  const std::string dir = std::filesystem::path(path).parent_path().string();
  ASSIGN_OR_RETURN(auto temp, MakeTemp(dir.empty() ? "." : dir));
  absl::Status st = WriteAllFd(temp.second, bytes, temp.first);
  if (st.ok()) {
    st = SyncAndClose(temp.second, temp.first);
  } else {
    ::close(temp.second);
  }
  if (st.ok() && ::rename(temp.first.c_str(), path.c_str()) != 0) st = ErrnoError("rename", path);
  if (!st.ok()) {
    ::unlink(temp.first.c_str());
    return st;
  }
  return FsyncDir(dir.empty() ? "." : dir);
}

absl::StatusOr<std::string> ReadFile(const std::string& path, int64_t max_size) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return ErrnoError("open", path);
  struct stat sb;
  if (::fstat(fd, &sb) != 0) {
    absl::Status st = ErrnoError("stat", path);
    ::close(fd);
    return st;
  }
  if (sb.st_size > max_size) {
    ::close(fd);
    return absl::ResourceExhaustedError(
        absl::StrCat("file '", path, "' is ", sb.st_size, " bytes, limit ", max_size));
  }
  std::string out(static_cast<size_t>(sb.st_size), '\0');
  size_t got = 0;
  while (got < out.size()) {
    const ssize_t n = ::read(fd, out.data() + got, out.size() - got);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      absl::Status st = n < 0 ? ErrnoError("read", path)
                              : absl::DataLossError(absl::StrCat("file '", path, "' shrank"));
      ::close(fd);
      return st;
    }
    got += static_cast<size_t>(n);
  }
  ::close(fd);
  return out;
}

// --- BlobWriter ---

BlobWriter::BlobWriter(const Cas* cas, Digest expected, std::string temp_path, int fd,
                       bool by_content)
    : cas_(cas),
      expected_(std::move(expected)),
      by_content_(by_content),
      temp_path_(std::move(temp_path)),
      fd_(fd) {}

BlobWriter::~BlobWriter() {
  if (fd_ >= 0) ::close(fd_);
  if (!done_) ::unlink(temp_path_.c_str());
}

absl::Status BlobWriter::Append(int64_t offset, absl::string_view data) {
  if (done_) return absl::FailedPreconditionError("blob writer already finished");
  if (offset != written_) {
    return absl::InvalidArgumentError(
        absl::StrCat("blob ", expected_.hash, ": chunk offset ", offset, ", expected ", written_));
  }
  if (written_ + static_cast<int64_t>(data.size()) > expected_.size) {
    if (by_content_) {
      return absl::ResourceExhaustedError(absl::StrCat(
          "blob of unknown digest: more than the limit of ", expected_.size, " bytes"));
    }
    return absl::DataLossError(absl::StrCat("blob ", expected_.hash, ": more than the declared ",
                                            expected_.size, " bytes"));
  }
  RETURN_IF_ERROR(WriteAllFd(fd_, data, temp_path_));
  sha_.Update(data);
  written_ += static_cast<int64_t>(data.size());
  return absl::OkStatus();
}

absl::Status BlobWriter::Commit() {
  if (done_) return absl::FailedPreconditionError("blob writer already finished");
  done_ = true;  // from here on, failure or success, the writer is spent
  const std::string hash = sha_.FinishHex();
  if (by_content_) expected_ = {hash, written_};
  absl::Status st;
  if (written_ != expected_.size) {
    st = absl::DataLossError(absl::StrCat("blob ", expected_.hash, ": got ", written_,
                                          " bytes, digest says ", expected_.size));
  } else if (hash != expected_.hash) {
    st = absl::DataLossError(
        absl::StrCat("blob ", expected_.hash, ": content hashes to ", hash, " (digest mismatch)"));
  }
  if (st.ok())
    st = SyncAndClose(fd_, temp_path_);
  else
    ::close(fd_);
  fd_ = -1;
  if (st.ok()) st = cas_->Publish(temp_path_, expected_.hash);
  if (!st.ok()) ::unlink(temp_path_.c_str());
  return st;
}

// --- BlobReader ---

BlobReader::~BlobReader() { ::close(fd_); }

absl::StatusOr<std::string> BlobReader::Read(int64_t offset, int64_t max_bytes) const {
  if (offset < 0 || offset > size_ || max_bytes < 0) {
    return absl::OutOfRangeError(
        absl::StrCat("blob ", what_, ": offset ", offset, " outside 0..", size_));
  }
  std::string out(static_cast<size_t>(std::min(max_bytes, size_ - offset)), '\0');
  size_t got = 0;
  while (got < out.size()) {
    const ssize_t n = ::pread(fd_, out.data() + got, out.size() - got,
                              static_cast<off_t>(offset + static_cast<int64_t>(got)));
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return ErrnoError("read blob", what_);
    if (n == 0) return absl::DataLossError(absl::StrCat("blob ", what_, " is truncated on disk"));
    got += static_cast<size_t>(n);
  }
  return out;
}

// --- Cas ---

absl::StatusOr<std::unique_ptr<Cas>> Cas::Open(const std::string& root) {
  RETURN_IF_ERROR(MakeDirs(root + "/cas"));
  RETURN_IF_ERROR(MakeDirs(root + "/tmp"));
  return std::unique_ptr<Cas>(new Cas(root));
}

std::string Cas::PathOf(absl::string_view hash) const {
  return absl::StrCat(root_, "/cas/", hash.substr(0, 2), "/", hash);
}

bool Cas::Has(const Digest& d) const {
  if (!IsValidHash(d.hash)) return false;
  struct stat sb;
  if (::stat(PathOf(d.hash).c_str(), &sb) != 0) return false;
  return sb.st_size == d.size;
}

absl::StatusOr<std::unique_ptr<BlobWriter>> Cas::NewWriter(const Digest& expected,
                                                           int64_t max_size) const {
  if (!IsValidHash(expected.hash)) {
    return absl::InvalidArgumentError(
        absl::StrCat("digest hash '", expected.hash, "' is not 64 lowercase hex characters"));
  }
  if (expected.size < 0 || expected.size > max_size) {
    return absl::InvalidArgumentError(
        absl::StrCat("blob ", expected.hash, ": size ", expected.size, " outside 0..", max_size));
  }
  ASSIGN_OR_RETURN(auto temp, MakeTemp(root_ + "/tmp"));
  return std::unique_ptr<BlobWriter>(
      new BlobWriter(this, expected, temp.first, temp.second, /*by_content=*/false));
}

absl::StatusOr<std::unique_ptr<BlobWriter>> Cas::NewContentWriter(int64_t max_size) const {
  ASSIGN_OR_RETURN(auto temp, MakeTemp(root_ + "/tmp"));
  return std::unique_ptr<BlobWriter>(
      new BlobWriter(this, Digest{"", max_size}, temp.first, temp.second, /*by_content=*/true));
}

absl::StatusOr<Digest> Cas::Put(absl::string_view bytes) const {
  Digest d = DigestOf(bytes);
  if (Has(d)) return d;
  ASSIGN_OR_RETURN(auto writer, NewWriter(d, d.size));
  RETURN_IF_ERROR(writer->Append(0, bytes));
  RETURN_IF_ERROR(writer->Commit());
  return d;
}

absl::Status Cas::Publish(const std::string& temp_path, const std::string& hash) const {
  const std::string dir = absl::StrCat(root_, "/cas/", hash.substr(0, 2));
  RETURN_IF_ERROR(MakeDirs(dir));
  const std::string final_path = PathOf(hash);
  // Identical content may race in from two writers; rename is atomic, both are correct.
  if (::rename(temp_path.c_str(), final_path.c_str()) != 0) {
    return ErrnoError("rename blob into", final_path);
  }
  return FsyncDir(dir);
}

absl::StatusOr<std::unique_ptr<BlobReader>> Cas::OpenBlob(const Digest& d) const {
  if (!IsValidHash(d.hash)) {
    return absl::InvalidArgumentError(
        absl::StrCat("digest hash '", d.hash, "' is not 64 lowercase hex characters"));
  }
  const std::string path = PathOf(d.hash);
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return absl::NotFoundError(absl::StrCat("blob ", d.ToString(), " not found"));
  struct stat sb;
  if (::fstat(fd, &sb) != 0 || sb.st_size != d.size) {
    ::close(fd);
    return absl::NotFoundError(absl::StrCat("blob ", d.ToString(), " not found"));
  }
  return std::unique_ptr<BlobReader>(new BlobReader(fd, sb.st_size, d.hash));
}

absl::StatusOr<std::string> Cas::ReadBlob(const Digest& d, int64_t max_size) const {
  ASSIGN_OR_RETURN(std::string bytes, ReadAll(d.hash, max_size));
  if (static_cast<int64_t>(bytes.size()) != d.size) {
    return absl::DataLossError(absl::StrCat("blob ", d.hash, " has ", bytes.size(),
                                            " bytes, the reference says ", d.size));
  }
  return bytes;
}

absl::StatusOr<std::string> Cas::ReadAll(absl::string_view hash, int64_t max_size) const {
  if (!IsValidHash(hash)) {
    return absl::InvalidArgumentError(
        absl::StrCat("digest hash '", hash, "' is not 64 lowercase hex characters"));
  }
  auto bytes = ReadFile(PathOf(hash), max_size);
  if (absl::IsNotFound(bytes.status())) {
    return absl::NotFoundError(absl::StrCat("blob ", hash, " not found"));
  }
  if (!bytes.ok()) return bytes.status();
  if (Sha256Hex(*bytes) != hash) {
    return absl::DataLossError(absl::StrCat("blob ", hash, " is corrupt on disk"));
  }
  return bytes;
}

}  // namespace cloudgi
