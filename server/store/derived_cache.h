// A bounded on-disk cache of derived data: results a bake can always compute again (sun shadow
// map blocks, point and spot shadow maps), named by the digest of everything that determines
// them, so a later bake of an edited scene renders only what its edits changed (issue 6).
//
// <dir>/<key[0:2]>/<key>: a 32-byte header (magic, payload size, payload checksum) + payload.
// A cache is never a source of truth: a missing, truncated or damaged entry is a miss, never an
// error; writes go to a temp file and are renamed into place (no fsync: a crash loses entries,
// never corrupts one, since a reader checks the size and the checksum). The least recently used
// entries (file mtime, touched on every hit) are removed once the cache holds more than its
// limit. Entries of another baker build can never match: every key is salted with the build.
#ifndef CLOUDGI_SERVER_STORE_DERIVED_CACHE_H_
#define CLOUDGI_SERVER_STORE_DERIVED_CACHE_H_

#include <atomic>
#include <cstdint>
#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace cloudgi {

class DerivedCache {
 public:
  // Creates `dir` if missing. `salt` (the baker build) is mixed into every key; `max_bytes`
  // bounds what Trim() leaves (entries with their headers).
  static absl::StatusOr<DerivedCache> Open(std::string dir, std::string salt, int64_t max_bytes);
  DerivedCache(DerivedCache&& other) noexcept;

  // The entry stored under `key` (any string: it is hashed with the salt), or nullopt.
  std::optional<std::string> Get(absl::string_view key) const;
  // Stores `bytes` under `key`, replacing any entry. Errors (disk full) are for logging only:
  // the bake goes on without the entry.
  absl::Status Put(absl::string_view key, absl::string_view bytes) const;
  // Removes least recently used entries until at most max_bytes remain; returns the bytes held.
  absl::StatusOr<int64_t> Trim() const;

  // What this process looked up and found (tests, benchmarks).
  int64_t hits() const { return hits_.load(); }
  int64_t misses() const { return misses_.load(); }
  const std::string& dir() const { return dir_; }

 private:
  DerivedCache(std::string dir, std::string salt, int64_t max_bytes)
      : dir_(std::move(dir)), salt_(std::move(salt)), max_bytes_(max_bytes) {}
  std::string PathOf(absl::string_view key) const;

  std::string dir_, salt_;
  int64_t max_bytes_ = 0;
  mutable std::atomic<int64_t> hits_{0}, misses_{0};
};

// A fast 64-bit checksum of `bytes` (not cryptographic: it detects damage, the key names).
uint64_t DerivedChecksum(absl::string_view bytes);

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_STORE_DERIVED_CACHE_H_
