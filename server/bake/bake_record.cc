#include "server/bake/bake_record.h"

#include "absl/strings/str_cat.h"
#include "common/byte_io.h"
#include "common/status_macros.h"

namespace cloudgi {
namespace {

constexpr char kRecordMagic[] = "CGIREC03";

void PutString(ByteWriter& w, const std::string& s) {
  w.PutU32(static_cast<uint32_t>(s.size()));
  w.PutBytes(s.data(), s.size());
}

absl::Status GetString(ByteReader& r, std::string& s) {
  uint32_t n = 0;
  RETURN_IF_ERROR(r.GetU32(n));
  if (n > r.remaining()) return absl::InvalidArgumentError("truncated blob");
  s.resize(n);
  return r.GetBytes(s.data(), n);
}

void PutDouble(ByteWriter& w, double v) { w.PutBytes(&v, sizeof(v)); }

}  // namespace

std::string EncodeBakeRecordHeader(uint32_t models) {
  ByteWriter w;
  w.PutBytes(kRecordMagic, 8);
  w.PutU32(models);
  return std::move(w).Take();
}

std::string EncodeBakeRecordEntry(const std::string& id, const RecordedModel& m) {
  ByteWriter w;
  PutString(w, id);
  w.PutFloats(&m.bounds.lo.x, 3);
  w.PutFloats(&m.bounds.hi.x, 3);
  PutDouble(w, m.mean_irradiance);
  PutDouble(w, m.reuse_bound);
  PutString(w, m.baked_in);
  w.PutU32(static_cast<uint32_t>(m.surfels.size()));
  w.PutU32(static_cast<uint32_t>(m.radiosity.size()));
  w.PutBytes(m.surfels.data(), m.surfels.size() * sizeof(Surfel));
  w.PutBytes(m.hidden.data(), m.hidden.size());
  for (const std::vector<glm::vec3>& b : m.radiosity) {
    if (!b.empty()) w.PutFloats(&b[0].x, 3 * b.size());
  }
  if (!m.surfels.empty()) {
    w.PutFloats(&m.indirect[0].x, 3 * m.surfels.size());
    w.PutFloats(m.drift.data(), m.surfels.size());
  }
  return std::move(w).Take();
}

std::string EncodeBakeRecord(const BakeRecord& record) {
  std::string bytes = EncodeBakeRecordHeader(static_cast<uint32_t>(record.models.size()));
  for (const auto& [id, m] : record.models) bytes += EncodeBakeRecordEntry(id, m);
  return bytes;
}

absl::StatusOr<BakeRecord> DecodeBakeRecord(absl::string_view bytes) {
  ByteReader r(bytes);
  char magic[8] = {};
  if (!r.GetBytes(magic, 8).ok() || std::string(magic, 8) != kRecordMagic) {
    return absl::InvalidArgumentError("bake record: not a CloudGI bake record (version 3)");
  }
  BakeRecord record;
  uint32_t count = 0;
  RETURN_IF_ERROR(r.GetU32(count));
  for (uint32_t i = 0; i < count; ++i) {
    std::string id;
    RETURN_IF_ERROR(GetString(r, id));
    RecordedModel m;
    RETURN_IF_ERROR(r.GetFloats(&m.bounds.lo.x, 3));
    RETURN_IF_ERROR(r.GetFloats(&m.bounds.hi.x, 3));
    RETURN_IF_ERROR(r.GetBytes(&m.mean_irradiance, sizeof(double)));
    RETURN_IF_ERROR(r.GetBytes(&m.reuse_bound, sizeof(double)));
    RETURN_IF_ERROR(GetString(r, m.baked_in));
    uint32_t surfels = 0, bounces = 0;
    RETURN_IF_ERROR(r.GetU32(surfels));
    RETURN_IF_ERROR(r.GetU32(bounces));
    if (static_cast<uint64_t>(surfels) * (sizeof(Surfel) + 17 + 12ull * bounces) > r.remaining()) {
      return absl::InvalidArgumentError(absl::StrCat("bake record: model '", id, "' is truncated"));
    }
    m.surfels.resize(surfels);
    RETURN_IF_ERROR(r.GetBytes(m.surfels.data(), surfels * sizeof(Surfel)));
    m.hidden.resize(surfels);
    RETURN_IF_ERROR(r.GetBytes(m.hidden.data(), surfels));
    m.radiosity.assign(bounces, std::vector<glm::vec3>(surfels));
    for (std::vector<glm::vec3>& b : m.radiosity) {
      if (surfels > 0) RETURN_IF_ERROR(r.GetFloats(&b[0].x, 3 * b.size()));
    }
    m.indirect.resize(surfels);
    m.drift.resize(surfels);
    if (surfels > 0) {
      RETURN_IF_ERROR(r.GetFloats(&m.indirect[0].x, 3 * surfels));
      RETURN_IF_ERROR(r.GetFloats(m.drift.data(), surfels));
    }
    record.models.emplace(std::move(id), std::move(m));
  }
  if (r.remaining() != 0) return absl::InvalidArgumentError("bake record: trailing bytes");
  return record;
}

}  // namespace cloudgi
