#include "server/store/derived_cache.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <tuple>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/digest.h"

namespace cloudgi {
namespace {

namespace fs = std::filesystem;

constexpr char kMagic[8] = {'C', 'G', 'I', 'D', 'E', 'R', '0', '1'};
struct Header {
  char magic[8];
  uint64_t size;      // payload bytes
  uint64_t checksum;  // DerivedChecksum(payload)
  uint64_t reserved;
};
static_assert(sizeof(Header) == 32);

std::atomic<uint64_t> g_temp_counter{0};

}  // namespace

uint64_t DerivedChecksum(absl::string_view bytes) {
  // 8 bytes at a time through a multiply-xorshift mix; the tail and the length are folded in.
  uint64_t h = 0x9e3779b97f4a7c15ull ^ bytes.size();
  const auto mix = [&h](uint64_t w) {
    h ^= w * 0xff51afd7ed558ccdull;
    h = (h << 27 | h >> 37) * 0xc4ceb9fe1a85ec53ull;
  };
  size_t i = 0;
  for (; i + 8 <= bytes.size(); i += 8) {
    uint64_t w;
    std::memcpy(&w, bytes.data() + i, sizeof(w));
    mix(w);
  }
  uint64_t tail = 0;
  if (i < bytes.size()) std::memcpy(&tail, bytes.data() + i, bytes.size() - i);
  mix(tail);
  return h ^ (h >> 31);
}

absl::StatusOr<DerivedCache> DerivedCache::Open(std::string dir, std::string salt,
                                                int64_t max_bytes) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) {
    return absl::InternalError(
        absl::StrCat("derived-data cache: cannot create '", dir, "': ", ec.message()));
  }
  return DerivedCache(std::move(dir), std::move(salt), max_bytes);
}

DerivedCache::DerivedCache(DerivedCache&& other) noexcept
    : dir_(std::move(other.dir_)),
      salt_(std::move(other.salt_)),
      max_bytes_(other.max_bytes_),
      hits_(other.hits_.load()),
      misses_(other.misses_.load()) {}

std::string DerivedCache::PathOf(absl::string_view key) const {
  Sha256 h;
  h.Update(salt_);
  h.Update("\n", 1);
  h.Update(key);
  const std::string name = h.FinishHex();
  return absl::StrCat(dir_, "/", name.substr(0, 2), "/", name);
}

std::optional<std::string> DerivedCache::Get(absl::string_view key) const {
  const std::string path = PathOf(key);
  const int fd = open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    ++misses_;
    return std::nullopt;
  }
  std::optional<std::string> out;
  Header header{};
  struct stat st {};
  if (fstat(fd, &st) == 0 && pread(fd, &header, sizeof(header), 0) == sizeof(header) &&
      std::memcmp(header.magic, kMagic, sizeof(kMagic)) == 0 &&
      static_cast<uint64_t>(st.st_size) == sizeof(header) + header.size) {
    std::string bytes(header.size, '\0');
    if (pread(fd, bytes.data(), bytes.size(), sizeof(header)) ==
            static_cast<ssize_t>(bytes.size()) &&
        DerivedChecksum(bytes) == header.checksum) {
      out = std::move(bytes);
    }
  }
  close(fd);
  if (!out) {
    ++misses_;
    unlink(path.c_str());  // damaged: the next Put writes it again
    return std::nullopt;
  }
  ++hits_;
  utimensat(AT_FDCWD, path.c_str(), nullptr, 0);  // recently used: Trim keeps it longer
  return out;
}

absl::Status DerivedCache::Put(absl::string_view key, absl::string_view bytes) const {
  const std::string path = PathOf(key);
  std::error_code ec;
  fs::create_directories(fs::path(path).parent_path(), ec);
  const std::string temp = absl::StrCat(dir_, "/tmp-", getpid(), "-", g_temp_counter++);
  const int fd = open(temp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) {
    return absl::InternalError(
        absl::StrCat("derived-data cache: create '", temp, "': ", std::strerror(errno)));
  }
  Header header{};
  std::memcpy(header.magic, kMagic, sizeof(kMagic));
  header.size = bytes.size();
  header.checksum = DerivedChecksum(bytes);
  const bool written = write(fd, &header, sizeof(header)) == sizeof(header) &&
                       write(fd, bytes.data(), bytes.size()) == static_cast<ssize_t>(bytes.size());
  const int saved = errno;
  close(fd);
  if (!written || rename(temp.c_str(), path.c_str()) != 0) {
    unlink(temp.c_str());
    return absl::ResourceExhaustedError(
        absl::StrCat("derived-data cache: writing '", path,
                     "' failed: ", std::strerror(written ? errno : saved)));
  }
  return absl::OkStatus();
}

absl::StatusOr<int64_t> DerivedCache::Trim() const {
  std::vector<std::tuple<fs::file_time_type, int64_t, fs::path>> entries;
  int64_t total = 0;
  std::error_code ec;
  for (fs::recursive_directory_iterator it(dir_, ec), end; !ec && it != end; it.increment(ec)) {
    if (!it->is_regular_file(ec)) continue;
    const int64_t size = static_cast<int64_t>(it->file_size(ec));
    const fs::file_time_type when = it->last_write_time(ec);
    if (ec) continue;  // removed by another bake meanwhile
    entries.emplace_back(when, size, it->path());
    total += size;
  }
  if (ec) {
    return absl::InternalError(
        absl::StrCat("derived-data cache: listing '", dir_, "': ", ec.message()));
  }
  std::sort(entries.begin(), entries.end());  // oldest first
  for (const auto& [when, size, path] : entries) {
    if (total <= max_bytes_) break;
    if (fs::remove(path, ec)) total -= size;
  }
  return total;
}

}  // namespace cloudgi
