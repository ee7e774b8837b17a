// K-nearest interpolation of surfel irradiance to lightmap samples (design §4 step 7) on a CPU
// uniform grid, and the compute pass that adds the result to the direct radiance.
//
// Grid: cubic cells of two surfel spacings (spacing = sqrt(mean surfel area)), stored sparsely
// by cell key, each cell's surfels in index order. A query visits shells of cells around the
// sample's cell (Chebyshev radius r = 0, 1, ...); after shell r every surfel within r cells of
// the sample has been seen, so it stops once K agreeing surfels lie within that distance.
#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "cloudgi_shaders.h"
#include "common/status_macros.h"
#include "server/bake/indirect.h"
#include "server/gpu/commands.h"

namespace cloudgi {
namespace {

constexpr float kInvPi = 0.318309886183791f;

struct Candidate {
  float d2;
  uint32_t index;
  float dot;
  bool operator<(const Candidate& o) const {
    return d2 < o.d2 || (d2 == o.d2 && index < o.index);  // stable: ties by surfel index
  }
};

VkDescriptorSetLayoutBinding Binding(uint32_t binding, VkDescriptorType type) {
  return {binding, type, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr};
}

struct AddPush {
  int32_t width, height;   // samples
  int32_t supersample;     // samples per texel per axis
  int32_t texels_per_row;  // of the per-texel buffer
};

// Texel rows of G-buffer read back at a time (positions and normals, 32 bytes a sample).
uint32_t band_texel_rows = IndirectLight::kAddBandTexelRows;  // SetBandTexelRowsForTesting

}  // namespace

int64_t IndirectLight::CellKey(const glm::ivec3& c) const {
  // 21 bits per axis (offset so negative cells stay distinct); cells are bounded by the scene.
  constexpr int64_t kOff = 1 << 20, kMask = (1 << 21) - 1;
  return ((c.x + kOff) & kMask) | (((c.y + kOff) & kMask) << 21) | (((c.z + kOff) & kMask) << 42);
}

void IndirectLight::BuildGrid() {
  grid_.clear();
  if (surfels_.empty()) return;
  double area = 0;
  glm::vec3 lo = surfels_.front().position, hi = lo;
  for (const Surfel& s : surfels_) {
    area += s.area;
    lo = glm::min(lo, s.position);
    hi = glm::max(hi, s.position);
  }
  const float spacing = static_cast<float>(std::sqrt(area / static_cast<double>(surfels_.size())));
  // At least 1/2^20 of the scene extent per cell, so the 21-bit cell keys never wrap.
  cell_ = std::max({2.0f * spacing, glm::length(hi - lo) * 1e-6f, 1e-6f});
  eps2_ = 0.25f * spacing * spacing;
  spacing_ = spacing;
  grid_lo_ = lo;
  for (uint32_t i = 0; i < surfels_.size(); ++i) {
    const glm::ivec3 c(glm::floor((surfels_[i].position - grid_lo_) / cell_));
    grid_[CellKey(c)].push_back(i);
  }
}

glm::vec3 IndirectLight::Interpolate(const glm::vec3& p, const glm::vec3& n, int32_t model) const {
  const glm::vec3 e = Interpolate(p, n, model, /*skip_inside=*/true);
  return e.x >= 0 ? e : Interpolate(p, n, model, /*skip_inside=*/false);
}

// One query; skip_inside leaves out surfels inside closed geometry. Returns -1 (a sentinel, all
// real values are >= 0) when skipping left nothing at all.
glm::vec3 IndirectLight::Interpolate(const glm::vec3& p, const glm::vec3& n, int32_t model,
                                     bool skip_inside) const {
  const float plane_tolerance = options_.other_model_plane_spacing * spacing_;
  if (surfels_.empty()) return glm::vec3(0.0f);
  const glm::ivec3 centre(glm::floor((p - grid_lo_) / cell_));
  const int max_r = std::max(1, static_cast<int>(options_.search_radius_cells));
  const size_t k = static_cast<size_t>(std::max(1, options_.k));
  std::vector<Candidate> agreeing;
  Candidate fallback{INFINITY, 0, -1.0f};  // nearest with any agreement (dot > 0)
  for (int r = 0; r <= max_r; ++r) {
    for (int dz = -r; dz <= r; ++dz) {
      for (int dy = -r; dy <= r; ++dy) {
        for (int dx = -r; dx <= r; ++dx) {
          if (std::max({std::abs(dx), std::abs(dy), std::abs(dz)}) != r) continue;  // shell only
          const auto it = grid_.find(CellKey(centre + glm::ivec3(dx, dy, dz)));
          if (it == grid_.end()) continue;
          for (const uint32_t i : it->second) {
            if (skip_inside && !inside_.empty() && inside_[i]) continue;
            const Surfel& s = surfels_[i];
            const glm::vec3 d = s.position - p;
            if (model >= 0 && !models_.empty() && models_[i] != model &&
                std::abs(glm::dot(n, d)) > plane_tolerance) {
              continue;
            }
            const Candidate c{glm::dot(d, d), i, glm::dot(n, s.normal)};
            if (c.dot >= options_.min_normal_dot) agreeing.push_back(c);
            if (c.dot > 0 && c < fallback) fallback = c;
          }
        }
      }
    }
    const float reach = static_cast<float>(r) * cell_;
    const size_t near = static_cast<size_t>(
        std::count_if(agreeing.begin(), agreeing.end(),
                      [&](const Candidate& c) { return c.d2 <= reach * reach; }));
    if (near >= k) break;
  }
  if (agreeing.empty()) {
    if (fallback.dot > 0) return indirect_[fallback.index];
    return skip_inside ? glm::vec3(-1.0f) : glm::vec3(0.0f);
  }
  const size_t take = std::min(k, agreeing.size());
  std::partial_sort(agreeing.begin(), agreeing.begin() + static_cast<ptrdiff_t>(take),
                    agreeing.end());
  glm::dvec3 sum(0.0);
  double weights = 0;
  for (size_t j = 0; j < take; ++j) {
    const Candidate& c = agreeing[j];
    const double w = std::pow(static_cast<double>(c.dot), options_.normal_power) / (c.d2 + eps2_);
    sum += w * glm::dvec3(indirect_[c.index]);
    weights += w;
  }
  return glm::vec3(sum / weights);
}

struct IndirectLight::AddPipeline {
  gpu::DescriptorSetLayout layout;
  gpu::ShaderModule shader;
  gpu::ComputePipeline pipeline;
};

absl::Status IndirectLight::CreatePipeline(const gpu::Context& ctx) {
  ASSIGN_OR_RETURN(
      add_, ctx.Cached<AddPipeline>("add indirect", [&]() -> absl::StatusOr<AddPipeline> {
        AddPipeline p;
        ASSIGN_OR_RETURN(p.layout, gpu::DescriptorSetLayout::Create(
                                       ctx, {Binding(0, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE),
                                             Binding(1, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER)}));
        ASSIGN_OR_RETURN(p.shader, gpu::ShaderModule::Create(ctx, spv::kSpv_add_indirect_comp,
                                                             spv::kSpv_add_indirect_comp_words,
                                                             "add_indirect.comp"));
        ASSIGN_OR_RETURN(p.pipeline, gpu::ComputePipeline::Create(
                                         ctx, p.shader, {p.layout.handle()}, sizeof(AddPush)));
        return p;
      }));
  return absl::OkStatus();
}

void IndirectLight::SetBandTexelRowsForTesting(uint32_t rows) {
  band_texel_rows = rows > 0 ? rows : kAddBandTexelRows;
}

absl::Status IndirectLight::AddTo(const gpu::Context& ctx, absl::string_view what, int32_t model,
                                  const GBuffer& gbuffer, const gpu::Image& radiance) const {
  const uint32_t w = radiance.width(), h = radiance.height();
  if (gbuffer.position.width() != w || gbuffer.position.height() != h) {
    return absl::InvalidArgumentError(absl::StrCat(
        "indirect light for ", std::string(what), ": G-buffer ", gbuffer.position.width(), "x",
        gbuffer.position.height(), " but radiance ", w, "x", h));
  }
  // Indirect light is smooth at texel scale: one interpolation per texel, at the mean position
  // and normal of its covered samples, shared by them (chunks start on texel boundaries). The
  // G-buffer comes back a band of texel rows at a time, and the light goes up one value per
  // texel: a whole chunk's positions, normals and per-sample light took 64 bytes a sample
  // (64 MiB for a 1024² chunk, beside the G-buffer itself).
  const uint32_t f = static_cast<uint32_t>(std::max(1, gbuffer.supersample));
  const uint32_t tw = (w + f - 1) / f, th = (h + f - 1) / f;
  std::vector<glm::vec4> add(static_cast<size_t>(tw) * th, glm::vec4(0.0f));
  const uint32_t band = std::min(h, band_texel_rows * f);  // sample rows
  const size_t band_bytes = static_cast<size_t>(w) * band * sizeof(glm::vec4);
  ASSIGN_OR_RETURN(gpu::Buffer staging,
                   gpu::Buffer::Create(ctx, 2 * band_bytes, VK_BUFFER_USAGE_TRANSFER_DST_BIT));
  std::vector<glm::vec4> pos(static_cast<size_t>(w) * band), nrm(pos.size());
  for (uint32_t y0 = 0; y0 < h; y0 += band) {
    const uint32_t rows = std::min(band, h - y0);
    const size_t bytes = static_cast<size_t>(w) * rows * sizeof(glm::vec4);
    RETURN_IF_ERROR(ctx.Submit("indirect light's G-buffer rows", [&](VkCommandBuffer cmd) {
      gpu::RecordDownload(cmd, gbuffer.position, VK_IMAGE_LAYOUT_GENERAL,
                          VK_PIPELINE_STAGE_2_ALL_COMMANDS_BIT, staging, 0, y0, rows);
      gpu::RecordDownload(cmd, gbuffer.normal, VK_IMAGE_LAYOUT_GENERAL,
                          VK_PIPELINE_STAGE_2_ALL_COMMANDS_BIT, staging, band_bytes, y0, rows);
    }));
    staging.Download(pos.data(), bytes, 0);
    staging.Download(nrm.data(), bytes, band_bytes);
    for (uint32_t ty = y0 / f; ty * f < y0 + rows; ++ty) {
      for (uint32_t tx = 0; tx * f < w; ++tx) {
        glm::dvec3 p_sum(0.0), n_sum(0.0);
        int covered = 0;
        for (uint32_t y = ty * f; y < std::min(y0 + rows, ty * f + f); ++y) {
          for (uint32_t x = tx * f; x < std::min(w, tx * f + f); ++x) {
            const size_t i = static_cast<size_t>(y - y0) * w + x;
            if (!(pos[i].w > 0) || !(glm::length(glm::vec3(nrm[i])) > 0.5f)) continue;
            p_sum += glm::dvec3(pos[i]);
            n_sum += glm::dvec3(nrm[i]);
            ++covered;
          }
        }
        const double len = glm::length(n_sum);
        if (covered == 0 || !(len > 1e-6)) continue;
        add[static_cast<size_t>(ty) * tw + tx] =
            glm::vec4(Interpolate(glm::vec3(p_sum / static_cast<double>(covered)),
                                  glm::vec3(n_sum / len), model) *
                          kInvPi,
                      0.0f);
      }
    }
  }
  ASSIGN_OR_RETURN(gpu::Buffer buffer, gpu::Buffer::Create(ctx, add.size() * sizeof(glm::vec4),
                                                           VK_BUFFER_USAGE_STORAGE_BUFFER_BIT));
  buffer.Upload(add.data(), add.size() * sizeof(glm::vec4));
  ASSIGN_OR_RETURN(
      gpu::DescriptorPool pool,
      gpu::DescriptorPool::Create(
          ctx, 1, {{VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, 1}, {VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1}}));
  ASSIGN_OR_RETURN(VkDescriptorSet set, pool.Allocate(add_->layout));
  gpu::DescriptorWriter(set)
      .BindImage(0, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, radiance.view(), VK_NULL_HANDLE,
                 VK_IMAGE_LAYOUT_GENERAL)
      .BindBuffer(1, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, buffer.handle())
      .Update(ctx);
  return ctx.Submit(
      absl::StrCat("indirect light of ", std::string(what)), [&](VkCommandBuffer cmd) {
        gpu::ComputeToComputeBarrier(cmd);  // after the direct pass's writes
        vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, add_->pipeline.handle());
        vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, add_->pipeline.layout(), 0, 1,
                                &set, 0, nullptr);
        const AddPush push{static_cast<int32_t>(w), static_cast<int32_t>(h),
                           static_cast<int32_t>(f), static_cast<int32_t>(tw)};
        vkCmdPushConstants(cmd, add_->pipeline.layout(), VK_SHADER_STAGE_COMPUTE_BIT, 0,
                           sizeof(push), &push);
        vkCmdDispatch(cmd, Groups(w), Groups(h), 1);
      });
}

}  // namespace cloudgi
