// Content-addressed blob storage on local disk (design §5): <root>/cas/<hash[0:2]>/<hash>.
// A blob becomes visible only once its bytes are durable and verified: writes go to a temp file
// under <root>/tmp, are fsynced, renamed into place, and the directory is fsynced.
#ifndef CLOUDGI_SERVER_STORE_CAS_H_
#define CLOUDGI_SERVER_STORE_CAS_H_

#include <cstdint>
#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/digest.h"

namespace cloudgi {

class Cas;

// Receives one blob's bytes in order. Nothing is visible until Commit() verifies the digest;
// an uncommitted writer deletes its temp file when destroyed.
class BlobWriter {
 public:
  ~BlobWriter();
  BlobWriter(const BlobWriter&) = delete;
  BlobWriter& operator=(const BlobWriter&) = delete;

  // `offset` must equal the number of bytes written so far (INVALID_ARGUMENT otherwise); the
  // total may not exceed the expected size (DATA_LOSS: the digest cannot match).
  absl::Status Append(int64_t offset, absl::string_view data);
  // DATA_LOSS when the size or SHA-256 differs from the expected digest.
  absl::Status Commit();
  int64_t written() const { return written_; }
  // The blob's digest: the expected one, or for a writer of Cas::NewContentWriter the bytes'
  // own once Commit() has succeeded.
  const Digest& digest() const { return expected_; }

 private:
  friend class Cas;
  BlobWriter(const Cas* cas, Digest expected, std::string temp_path, int fd, bool by_content);

  const Cas* cas_;
  Digest expected_;  // by_content_: hash unknown until Commit, size = the most bytes allowed
  bool by_content_;
  std::string temp_path_;
  int fd_;
  int64_t written_ = 0;
  Sha256 sha_;
  bool done_ = false;
};

// Random access to one stored blob.
class BlobReader {
 public:
  ~BlobReader();
  BlobReader(const BlobReader&) = delete;
  BlobReader& operator=(const BlobReader&) = delete;
  int64_t size() const { return size_; }
  // Reads up to `max_bytes` at `offset` (fewer at the end of the blob).
  absl::StatusOr<std::string> Read(int64_t offset, int64_t max_bytes) const;

 private:
  friend class Cas;
  BlobReader(int fd, int64_t size, std::string what) : fd_(fd), size_(size), what_(what) {}
  int fd_;
  int64_t size_;
  std::string what_;
};

class Cas {
 public:
  // Creates <root>/cas and <root>/tmp if missing.
  static absl::StatusOr<std::unique_ptr<Cas>> Open(const std::string& root);

  // True when a blob with this hash and size is stored. Invalid hashes are never present.
  bool Has(const Digest& d) const;
  // Starts a streamed write. INVALID_ARGUMENT for a malformed digest or one above `max_size`.
  absl::StatusOr<std::unique_ptr<BlobWriter>> NewWriter(const Digest& expected,
                                                        int64_t max_size) const;
  // Starts a streamed write of a blob whose digest is known only at its end (one made as it is
  // written): Commit() stores it under the SHA-256 of what was appended. Appending more than
  // `max_size` bytes is RESOURCE_EXHAUSTED.
  absl::StatusOr<std::unique_ptr<BlobWriter>> NewContentWriter(int64_t max_size) const;
  // Stores `bytes` (a no-op when present) and returns their digest.
  absl::StatusOr<Digest> Put(absl::string_view bytes) const;
  // NOT_FOUND when absent.
  absl::StatusOr<std::unique_ptr<BlobReader>> OpenBlob(const Digest& d) const;
  // Whole blob by hash alone (entity and manifest blobs are referenced by hash); fails with
  // RESOURCE_EXHAUSTED above `max_size` and DATA_LOSS when the bytes no longer match the hash.
  absl::StatusOr<std::string> ReadAll(absl::string_view hash, int64_t max_size) const;
  // ReadAll of a reference (hash and size); DATA_LOSS when the blob's size is not the
  // reference's. Errors name the blob.
  absl::StatusOr<std::string> ReadBlob(const Digest& d, int64_t max_size) const;

  std::string PathOf(absl::string_view hash) const;
  const std::string& root() const { return root_; }

 private:
  friend class BlobWriter;
  explicit Cas(std::string root) : root_(std::move(root)) {}
  // Moves a verified temp file into place durably.
  absl::Status Publish(const std::string& temp_path, const std::string& hash) const;

  std::string root_;
};

// fsyncs a directory so a rename or create inside it survives a crash.
absl::Status FsyncDir(const std::string& dir);
// Writes `bytes` to `path` durably and atomically (temp file beside it, fsync, rename, fsync dir).
absl::Status WriteFileAtomic(const std::string& path, absl::string_view bytes);
// Reads a whole file, refusing more than `max_size` bytes.
absl::StatusOr<std::string> ReadFile(const std::string& path, int64_t max_size);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_STORE_CAS_H_
