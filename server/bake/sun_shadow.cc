#include "server/bake/sun_shadow.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <utility>

#include "absl/strings/str_cat.h"
#include "cloudgi_shaders.h"
#include "common/check.h"
#include "common/status_macros.h"
#include "server/bake/canon.h"
#include "server/bake/direct_light_pass.h"
#include "server/gpu/commands.h"

namespace cloudgi {
namespace {

constexpr float kNothing = 1e30f;  // as shadow.frag clears it: no caster along that texel
int g_tile_override = 0;
int g_mask_region_override = 0;

// Rows of an affine map into a glm (column-major) matrix.
glm::mat4 FromRows(const glm::vec4& r0, const glm::vec4& r1, const glm::vec4& r2) {
  return glm::transpose(glm::mat4(r0, r1, r2, glm::vec4(0, 0, 0, 1)));
}

// World -> Vulkan clip of the tile of texels [x0, x0 + w) x [y0, y0 + h): clip x, y span the
// tile (row 0 = clip y -1 = the smallest v), clip z = depth / depth_range.
glm::mat4 TileViewProj(const SunShadowPlan& p, int x0, int y0, int w, int h) {
  const double left = p.origin.x + x0 * p.texel, top = p.origin.y + y0 * p.texel;
  const double sx = 2.0 / (w * p.texel), sy = 2.0 / (h * p.texel);
  return FromRows(
      glm::vec4(glm::vec3(glm::dvec3(p.right) * sx), -left * sx - 1.0),
      glm::vec4(glm::vec3(glm::dvec3(p.up) * sy), -top * sy - 1.0),
      glm::vec4(glm::vec3(glm::dvec3(p.forward) / p.depth_range), -p.depth_origin / p.depth_range));
}

void Corners(const Bounds& b, glm::vec3 out[8]) {
  for (int k = 0; k < 8; ++k) {
    out[k] = {(k & 1) ? b.hi.x : b.lo.x, (k & 2) ? b.hi.y : b.lo.y, (k & 4) ? b.hi.z : b.lo.z};
  }
}

}  // namespace

void SetSunTileSizeForTesting(int texels) { g_tile_override = std::max(0, texels); }
int SunTileSize() { return g_tile_override > 0 ? g_tile_override : kSunTileSize; }
void SetSunMaskRegionForTesting(int texels) { g_mask_region_override = std::max(0, texels); }
int SunMaskRegion() { return g_mask_region_override > 0 ? g_mask_region_override : kSunMaskRegion; }
int SunBlockSize() { return std::min(kSunRegionBlock, SunTileSize()); }

SunMaskGrid SunMaskGridFor(const SunShadowPlan& p, const Bounds& bounds) {
  glm::vec3 corners[8];
  Corners(bounds, corners);
  double lo_u = std::numeric_limits<double>::max(), lo_v = lo_u, hi_u = -lo_u, hi_v = -lo_u;
  for (const glm::vec3& c : corners) {
    const double u = (glm::dot(glm::dvec3(p.right), glm::dvec3(c)) - p.origin.x) / p.texel;
    const double v = (glm::dot(glm::dvec3(p.up), glm::dvec3(c)) - p.origin.y) / p.texel;
    lo_u = std::min(lo_u, u), hi_u = std::max(hi_u, u);
    lo_v = std::min(lo_v, v), hi_v = std::max(hi_v, v);
  }
  const auto clamp_to = [](double x, int n) {
    return static_cast<int>(std::clamp(x, 0.0, static_cast<double>(n)));
  };
  SunMaskGrid g;
  g.origin = {clamp_to(std::floor(lo_u) - 1, p.width), clamp_to(std::floor(lo_v) - 1, p.height)};
  g.end = {clamp_to(std::ceil(hi_u) + 1, p.width), clamp_to(std::ceil(hi_v) + 1, p.height)};
  g.step = std::max(64, std::min(SunTileSize(), SunMaskRegion()) - 2 * kSunMaskMargin);
  for (int cy = g.origin.y; cy < g.end.y; cy += g.step, ++g.rows) {
    g.columns = 0;
    for (int cx = g.origin.x; cx < g.end.x; cx += g.step, ++g.columns) {
      const glm::ivec4 core(cx, cy, std::min(cx + g.step, g.end.x), std::min(cy + g.step, g.end.y));
      const int rx = std::max(0, cx - kSunMaskMargin), ry = std::max(0, cy - kSunMaskMargin);
      const int rx1 = std::min(p.width, core.z + kSunMaskMargin);
      const int ry1 = std::min(p.height, core.w + kSunMaskMargin);
      g.chunks.push_back({core, glm::ivec4(rx, ry, rx1 - rx, ry1 - ry)});
    }
  }
  return g;
}

SunShadowPlan PlanSunShadow(const Light& light, const std::vector<ModelExtent>& models,
                            int64_t cache_bytes) {
  SunShadowPlan plan;
  plan.light_id = light.id;
  if (light.type != LightType::kDirectional || !light.casts_shadows) return plan;
  plan.forward = glm::normalize(light.direction);
  const glm::vec3 helper =
      std::abs(plan.forward.y) < 0.9f ? glm::vec3(0, 1, 0) : glm::vec3(1, 0, 0);
  plan.right = glm::normalize(glm::cross(helper, plan.forward));
  plan.up = glm::cross(plan.forward, plan.right);
  plan.source_radius = 0.5f * light.source_size;
  const double inf = std::numeric_limits<double>::infinity();
  glm::dvec3 lo(inf), hi(-inf);
  double density = 0;
  for (size_t i = 0; i < models.size(); ++i) {
    const ModelExtent& m = models[i];
    glm::vec3 corners[8];
    Corners(m.bounds, corners);
    glm::dvec3 mlo(inf), mhi(-inf);
    for (const glm::vec3& c : corners) {
      const glm::dvec3 q(glm::dot(plan.right, c), glm::dot(plan.up, c), glm::dot(plan.forward, c));
      mlo = glm::min(mlo, q);
      mhi = glm::max(mhi, q);
    }
    lo = glm::min(lo, mlo);
    hi = glm::max(hi, mhi);
    density = std::max(density, m.density);
    if (m.model->casts_shadows) {
      plan.casters.push_back(static_cast<uint32_t>(i));
      plan.footprints.push_back({mlo.x, mlo.y, mhi.x, mhi.y});
    }
  }
  if (plan.casters.empty()) return plan;
  const glm::dvec3 extent = hi - lo;
  double texel = 1.0 / (density * kSunShadowOversample);
  if (!std::isfinite(texel) || texel <= 0) texel = std::max(extent.x, extent.y) / 1024.0;
  texel = std::max(texel, 1e-5);
  plan.wanted_texel = texel;
  const double budget = static_cast<double>(std::max<int64_t>(cache_bytes, 1 << 20));
  const auto side = [&](double e, double t) { return std::ceil(e / t) + 2.0 * kSunMapPad; };
  for (int i = 0; i < 200; ++i) {
    const double bytes = side(extent.x, texel) * side(extent.y, texel) * sizeof(float);
    if (bytes <= budget) break;
    texel *= std::max(1.001, std::sqrt(bytes / budget));
  }
  plan.texel = texel;
  plan.width = static_cast<int>(side(extent.x, texel));
  plan.height = static_cast<int>(side(extent.y, texel));
  plan.origin = glm::dvec2(lo.x, lo.y) - kSunMapPad * texel;
  const double margin = 0.01 + 0.01 * extent.z;  // metres: nothing clips at the depth range ends
  plan.depth_origin = lo.z - margin;
  plan.depth_range = extent.z + 2.0 * margin;
  return plan;
}

absl::StatusOr<SunShadowPass> SunShadowPass::Create(const gpu::Context& ctx) {
  SunShadowPass p;
  RETURN_IF_ERROR(p.CreateMask(ctx));  // sun_mask.cc
  return p;
}

absl::StatusOr<DepthStore> DepthStore::Create(int width, int height, bool on_disk) {
  DepthStore d;
  d.width_ = width;
  d.height_ = height;
  d.blocks_x_ = (width + kBlock - 1) / kBlock;
  const size_t blocks = static_cast<size_t>(d.blocks_x_) * ((height + kBlock - 1) / kBlock);
  if (!on_disk) {
    d.memory_.resize(blocks);
    return d;
  }
  d.on_file_.assign(blocks, false);
  ASSIGN_OR_RETURN(d.file_, TempFile::Create("sun shadow cache"));
  return d;
}

bool DepthStore::TakeBlock(size_t index, std::vector<float>* block) {
  if (file_.open() || index >= memory_.size() || block->size() != kBlockFloats) return false;
  memory_[index] = std::move(*block);
  return true;
}

std::vector<float> DepthStore::ReleaseBlock(size_t index) {
  if (file_.open() || index >= memory_.size()) return {};
  return std::move(memory_[index]);
}

int64_t DepthStore::BytesHeld() const {
  int64_t n = 0;
  for (const std::vector<float>& b : memory_) n += static_cast<int64_t>(b.size() * sizeof(float));
  for (const bool b : on_file_) n += b ? static_cast<int64_t>(kBlockFloats * sizeof(float)) : 0;
  return n;
}

template <typename Fn>
absl::Status DepthStore::ForBlocks(int x, int y, int w, int h, Fn fn) const {
  CHECK(x >= 0 && y >= 0 && w >= 0 && h >= 0 && x + w <= width_ && y + h <= height_);
  for (int by = y / kBlock; by * kBlock < y + h; ++by) {
    for (int bx = x / kBlock; bx * kBlock < x + w; ++bx) {
      const int x0 = std::max(x, bx * kBlock), x1 = std::min(x + w, (bx + 1) * kBlock);
      const int y0 = std::max(y, by * kBlock), y1 = std::min(y + h, (by + 1) * kBlock);
      RETURN_IF_ERROR(fn(static_cast<size_t>(by) * blocks_x_ + bx, x0 - bx * kBlock,
                         y0 - by * kBlock, x1 - x0, y1 - y0));
    }
  }
  return absl::OkStatus();
}

absl::Status DepthStore::Write(int x, int y, int w, int h, const float* data) {
  std::vector<float> scratch;
  return ForBlocks(x, y, w, h, [&](size_t block, int bx, int by, int bw, int bh) -> absl::Status {
    // This block's part of the rectangle starts at map texel (x0, y0).
    const int x0 = bx + static_cast<int>(block % blocks_x_) * kBlock;
    const int y0 = by + static_cast<int>(block / blocks_x_) * kBlock;
    const float* from = data + static_cast<size_t>(y0 - y) * w + (x0 - x);
    if (!file_.open()) {
      std::vector<float>& b = memory_[block];
      if (b.empty()) b.assign(kBlockFloats, kNothing);
      for (int j = 0; j < bh; ++j) {
        std::copy_n(from + static_cast<size_t>(j) * w, bw,
                    &b[static_cast<size_t>(by + j) * kBlock + bx]);
      }
      return absl::OkStatus();
    }
    // On disk: the block's rows [by, by + bh) in one read-modify-write, or the whole block the
    // first time (its untouched texels then read "nothing").
    const bool fresh = !on_file_[block];
    const int r0 = fresh ? 0 : by, r1 = fresh ? kBlock : by + bh;
    scratch.assign(static_cast<size_t>(r1 - r0) * kBlock, kNothing);
    const size_t bytes = scratch.size() * sizeof(float);
    const int64_t at = static_cast<int64_t>((block * kBlockFloats + size_t(r0) * kBlock) * 4);
    if (!fresh && bw < kBlock) RETURN_IF_ERROR(file_.Read(at, scratch.data(), bytes));
    for (int j = 0; j < bh; ++j) {
      std::copy_n(from + static_cast<size_t>(j) * w, bw,
                  &scratch[static_cast<size_t>(by + j - r0) * kBlock + bx]);
    }
    RETURN_IF_ERROR(file_.Write(at, scratch.data(), bytes));
    on_file_[block] = true;
    return absl::OkStatus();
  });
}

absl::Status DepthStore::Read(int x, int y, int w, int h, float* data) const {
  std::vector<float> scratch;
  return ForBlocks(x, y, w, h, [&](size_t block, int bx, int by, int bw, int bh) -> absl::Status {
    const int x0 = bx + static_cast<int>(block % blocks_x_) * kBlock;
    const int y0 = by + static_cast<int>(block / blocks_x_) * kBlock;
    float* to = data + static_cast<size_t>(y0 - y) * w + (x0 - x);
    const float* rows = nullptr;  // the block's row `by` on, stride kBlock; null = nothing
    if (!file_.open()) {
      if (!memory_[block].empty()) rows = &memory_[block][static_cast<size_t>(by) * kBlock];
    } else if (on_file_[block]) {
      scratch.resize(static_cast<size_t>(bh) * kBlock);
      const size_t bytes = scratch.size() * sizeof(float);
      const int64_t at = static_cast<int64_t>((block * kBlockFloats + size_t(by) * kBlock) * 4);
      RETURN_IF_ERROR(file_.Read(at, scratch.data(), bytes));
      rows = scratch.data();
    }
    for (int j = 0; j < bh; ++j) {
      float* out = to + static_cast<size_t>(j) * w;
      if (rows) {
        std::copy_n(rows + static_cast<size_t>(j) * kBlock + bx, bw, out);
      } else {
        std::fill_n(out, bw, kNothing);
      }
    }
    return absl::OkStatus();
  });
}

std::vector<uint32_t> SunShadowPass::BlockCasters(const SunShadowPlan& plan, int x0, int y0, int w,
                                                  int h) {
  // A texel of slack: a caster touching the block's edge may cover its border texels.
  const double left = plan.origin.x + (x0 - 1) * plan.texel;
  const double top = plan.origin.y + (y0 - 1) * plan.texel;
  const double right = plan.origin.x + (x0 + w + 1) * plan.texel;
  const double bottom = plan.origin.y + (y0 + h + 1) * plan.texel;
  const bool known = plan.footprints.size() == plan.casters.size();  // else all of them
  std::vector<uint32_t> over;
  for (size_t i = 0; i < plan.casters.size(); ++i) {
    const glm::dvec4& f = known ? plan.footprints[i] : glm::dvec4(left, top, right, bottom);
    if (f.z >= left && f.x <= right && f.w >= top && f.y <= bottom) over.push_back(plan.casters[i]);
  }
  return over;
}

absl::Status SunShadowPass::RenderBlocks(const gpu::Context& ctx, const ShadowMapPass& shadow,
                                         const CasterGeometry& casters, SunShadowMap& map,
                                         const std::vector<int>& blocks) const {
  const SunShadowPlan& plan = map.plan;
  const int b = SunBlockSize(), bw = (plan.width + b - 1) / b;
  const DerivedCache* derived = casters.derived;
  struct Block {
    int x0, y0, w, h;
    std::vector<uint32_t> over;
    std::string key;
  };
  std::vector<Block> todo;
  for (const int index : blocks) {
    Block k{(index % bw) * b, (index / bw) * b, 0, 0, {}, {}};
    k.w = std::min(b, plan.width - k.x0), k.h = std::min(b, plan.height - k.y0);
    k.over = BlockCasters(plan, k.x0, k.y0, k.w, k.h);
    if (derived || keep_bytes_ > 0) {
      Canon c;
      c.Str("cloudgi-sun-block-v1");
      c.Vec(plan.forward), c.Vec(plan.right), c.Vec(plan.up);
      c.Double(plan.origin.x), c.Double(plan.origin.y), c.Double(plan.texel);
      c.Double(plan.depth_origin), c.Double(plan.depth_range);
      c.Int(k.x0), c.Int(k.y0), c.Int(k.w), c.Int(k.h);
      c.Int(static_cast<int64_t>(k.over.size()));
      for (const uint32_t m : k.over) c.Str(casters.KeyOf(m));
      k.key = c.Finish();
      if (map.block_keys.size() != map.depth.Blocks()) map.block_keys.resize(map.depth.Blocks());
      if (b == kSunRegionBlock) map.block_keys[static_cast<size_t>(index)] = k.key;
      // Kept by this pass from the last bake (a warm device): the block itself, no copy.
      if (auto it = kept_.find(k.key);
          it != kept_.end() && b == kSunRegionBlock &&
          map.depth.TakeBlock(static_cast<size_t>(index), &it->second)) {
        kept_bytes_held_ -= static_cast<int64_t>(kSunRegionBlock) * kSunRegionBlock * 4;
        kept_.erase(it);
        ++kept_taken_;
        continue;
      }
      const size_t bytes = static_cast<size_t>(k.w) * k.h * sizeof(float);
      if (!derived) {
        todo.push_back(std::move(k));
        continue;
      }
      if (std::optional<std::string> hit = derived->Get(k.key); hit && hit->size() == bytes) {
        RETURN_IF_ERROR(
            map.depth.Write(k.x0, k.y0, k.w, k.h, reinterpret_cast<const float*>(hit->data())));
        continue;
      }
    }
    todo.push_back(std::move(k));
  }
  ShadowMetric metric;
  metric.origin = glm::vec3(glm::dvec3(plan.forward) * plan.depth_origin);
  metric.far_distance = static_cast<float>(plan.depth_range);
  metric.planar = true;
  metric.sun_direction = plan.forward;
  const size_t block_bytes = static_cast<size_t>(b) * b * sizeof(float);
  std::vector<float> texels;
  CasterBatch batch;
  for (size_t first = 0; first < todo.size(); first += kSunBlockBatch) {
    const size_t n = std::min<size_t>(kSunBlockBatch, todo.size() - first);
    ASSIGN_OR_RETURN(const gpu::Buffer staging,
                     gpu::Buffer::Create(ctx, n * block_bytes, VK_BUFFER_USAGE_TRANSFER_DST_BIT));
    std::vector<gpu::Image> images;  // distance, depth per block
    for (size_t i = 0; i < n; ++i) {
      const uint32_t w = static_cast<uint32_t>(todo[first + i].w);
      const uint32_t h = static_cast<uint32_t>(todo[first + i].h);
      ASSIGN_OR_RETURN(gpu::Image distance,
                       gpu::Image::Create(
                           ctx, w, h, VK_FORMAT_R32_SFLOAT,
                           VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT | VK_IMAGE_USAGE_TRANSFER_SRC_BIT));
      ASSIGN_OR_RETURN(gpu::Image depth,
                       gpu::Image::Create(ctx, w, h, VK_FORMAT_D32_SFLOAT,
                                          VK_IMAGE_USAGE_DEPTH_STENCIL_ATTACHMENT_BIT));
      images.push_back(std::move(distance));
      images.push_back(std::move(depth));
    }
    batch.Clear();
    for (size_t i = 0; i < n; ++i) {
      RETURN_IF_ERROR(batch.Add(casters, todo[first + i].over).status());  // list i
    }
    RETURN_IF_ERROR(batch.Upload(ctx));
    const Block& head = todo[first];
    const std::string what = absl::StrCat("sun shadow blocks from ", head.x0, ",", head.y0,
                                          " of light '", plan.light_id, "'");
    RETURN_IF_ERROR(ctx.Submit(what, [&](VkCommandBuffer cmd) {
      for (size_t i = 0; i < n; ++i) {
        const Block& k = todo[first + i];
        const std::vector<ShadowFace> faces = {{TileViewProj(plan, k.x0, k.y0, k.w, k.h), 0, 0,
                                                static_cast<uint32_t>(k.w),
                                                static_cast<uint32_t>(k.h)}};
        shadow.RecordFaces(cmd, faces, metric, batch, i, images[2 * i], images[2 * i + 1]);
        gpu::RecordDownload(cmd, images[2 * i], VK_IMAGE_LAYOUT_GENERAL,
                            VK_PIPELINE_STAGE_2_COLOR_ATTACHMENT_OUTPUT_BIT, staging,
                            i * block_bytes);
      }
    }));
    for (size_t i = 0; i < n; ++i) {
      const Block& k = todo[first + i];
      texels.resize(static_cast<size_t>(k.w) * k.h);
      staging.Download(texels.data(), texels.size() * sizeof(float), i * block_bytes);
      RETURN_IF_ERROR(map.depth.Write(k.x0, k.y0, k.w, k.h, texels.data()));
      if (derived && !k.key.empty()) {
        // A failed write (disk full) only costs the next bake a render.
        derived
            ->Put(k.key, absl::string_view(reinterpret_cast<const char*>(texels.data()),
                                           texels.size() * sizeof(float)))
            .IgnoreError();
      }
    }
  }
  return absl::OkStatus();
}

void SunShadowPass::Keep(std::vector<SunShadowMap>& maps) const {
  kept_.clear();
  kept_bytes_held_ = 0;
  for (SunShadowMap& map : maps) {
    for (size_t i = 0; i < map.block_keys.size(); ++i) {
      if (map.block_keys[i].empty() || kept_bytes_held_ >= keep_bytes_) continue;
      std::vector<float> block = map.depth.ReleaseBlock(i);
      if (block.empty()) continue;
      kept_bytes_held_ += static_cast<int64_t>(block.size() * sizeof(float));
      kept_[map.block_keys[i]] = std::move(block);
    }
  }
}

absl::StatusOr<SunShadowMap> SunShadowPass::Render(const gpu::Context& ctx,
                                                   const ShadowMapPass& shadow,
                                                   const CasterGeometry& casters,
                                                   const SunShadowPlan& plan, bool on_disk,
                                                   const std::vector<Bounds>* only) const {
  SunShadowMap map;
  map.plan = plan;

  ASSIGN_OR_RETURN(map.depth, DepthStore::Create(plan.width, plan.height, on_disk));

  const int b = SunBlockSize();
  const int blocks = ((plan.width + b - 1) / b) * ((plan.height + b - 1) / b);
  if (only) {
    map.rendered.assign(static_cast<size_t>(blocks), false);
    RETURN_IF_ERROR(RenderRegions(ctx, shadow, casters, map, *only));
    return map;
  }
  std::vector<int> all(static_cast<size_t>(blocks));
  for (int i = 0; i < blocks; ++i) all[static_cast<size_t>(i)] = i;
  RETURN_IF_ERROR(RenderBlocks(ctx, shadow, casters, map, all));
  return map;
}

absl::Status SunShadowPass::RenderRegions(const gpu::Context& ctx, const ShadowMapPass& shadow,
                                          const CasterGeometry& casters, SunShadowMap& map,
                                          const std::vector<Bounds>& receivers) const {
  const SunShadowPlan& p = map.plan;
  if (map.rendered.empty() || p.width <= 0) return absl::OkStatus();  // a whole map
  const int b = SunBlockSize(), bw = (p.width + b - 1) / b;
  std::vector<bool> wanted(map.rendered.size(), false);
  for (const Bounds& bounds : receivers) {
    for (const SunMaskChunk& c : SunMaskGridFor(p, bounds).chunks) {  // what a mask uploads
      for (int by = c.region.y / b; by <= (c.region.y + c.region.w - 1) / b; ++by) {
        for (int bx = c.region.x / b; bx <= (c.region.x + c.region.z - 1) / b; ++bx) {
          wanted[static_cast<size_t>(by) * bw + bx] = true;
        }
      }
    }
  }
  std::vector<int> todo;
  for (size_t i = 0; i < wanted.size(); ++i) {
    if (wanted[i] && !map.rendered[i]) todo.push_back(static_cast<int>(i));
  }
  RETURN_IF_ERROR(RenderBlocks(ctx, shadow, casters, map, todo));
  for (const int i : todo) map.rendered[static_cast<size_t>(i)] = true;
  return absl::OkStatus();
}

}  // namespace cloudgi
