#include "common/gltf_materials.h"

#include <cmath>
#include <set>

#include "absl/strings/str_cat.h"
#include "common/digest.h"
#include "common/gltf_values.h"
#include "common/status_macros.h"

namespace cloudgi::gltf {
namespace {

// The encoded image behind texture `texture_index`, stored in `blobs`; returns its digest.
absl::StatusOr<Digest> TextureBlob(const LoadedModel& loaded, int texture_index,
                                   const std::string& what,
                                   std::map<std::string, std::string>* blobs) {
  const tinygltf::Model& model = loaded.model;
  if (texture_index < 0 || static_cast<size_t>(texture_index) >= model.textures.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": texture ", texture_index, " does not exist"));
  }
  const int source = model.textures[texture_index].source;
  if (source < 0 || static_cast<size_t>(source) >= model.images.size()) {
    return absl::InvalidArgumentError(absl::StrCat(
        what, ": texture ", texture_index, " has no PNG/JPEG image source (source ", source, ")"));
  }
  const tinygltf::Image& image = model.images[source];
  if (image.image.empty() || !image.as_is) {
    std::string message = absl::StrCat(what, ": texture ", texture_index, " image ", source);
    if (!image.name.empty()) absl::StrAppend(&message, " '", image.name, "'");
    if (!image.uri.empty()) absl::StrAppend(&message, " (uri '", image.uri, "')");
    absl::StrAppend(&message, " could not be read");
    if (!loaded.warnings.empty()) absl::StrAppend(&message, ": ", loaded.warnings);
    return absl::InvalidArgumentError(message);
  }
  std::string bytes(image.image.begin(), image.image.end());
  Digest digest = DigestOf(bytes);
  blobs->emplace(digest.hash, std::move(bytes));
  return digest;
}

absl::Status CheckTexCoord(int texcoord, const std::string& what) {
  if (texcoord != 0 && texcoord != 1) {
    return absl::InvalidArgumentError(absl::StrCat(
        what, ": texCoord ", texcoord, " is not supported (only TEXCOORD_0 and TEXCOORD_1)"));
  }
  return absl::OkStatus();
}

absl::StatusOr<AlphaMode> ParseAlphaMode(const std::string& mode, const std::string& what) {
  if (mode.empty() || mode == "OPAQUE") return AlphaMode::kOpaque;
  if (mode == "MASK") return AlphaMode::kMask;
  if (mode == "BLEND") return AlphaMode::kBlend;
  return absl::InvalidArgumentError(absl::StrCat(what, ": unknown alphaMode '", mode, "'"));
}

// Colour factors: `n` finite components, or the default when absent.
absl::Status ReadFactor(const std::vector<double>& values, int n, const std::string& what,
                        float* out) {
  if (values.empty()) return absl::OkStatus();
  if (values.size() != static_cast<size_t>(n)) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, " has ", values.size(), " components, expected ", n));
  }
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(values[i]) || values[i] < 0.0) {
      return absl::InvalidArgumentError(absl::StrCat(what, " component ", i, " = ", values[i],
                                                     " is not a finite non-negative number"));
    }
    out[i] = static_cast<float>(values[i]);
  }
  return absl::OkStatus();
}

}  // namespace

std::vector<std::string> MaterialIds(const tinygltf::Model& model) {
  std::vector<std::string> ids;
  std::set<std::string> used;
  for (size_t i = 0; i < model.materials.size(); ++i) {
    const std::string& name = model.materials[i].name;
    ids.push_back(MakeUnique(name.empty() ? absl::StrCat("material", i) : name, &used));
  }
  return ids;
}

absl::StatusOr<Material> ImportMaterial(const LoadedModel& loaded, int index, const std::string& id,
                                        absl::string_view file,
                                        std::map<std::string, std::string>* blobs) {
  const tinygltf::Material& gm = loaded.model.materials[index];
  const std::string what = absl::StrCat(file, ": material ", index, " '", id, "'");
  Material m;
  m.id = id;
  const tinygltf::PbrMetallicRoughness& pbr = gm.pbrMetallicRoughness;
  RETURN_IF_ERROR(
      ReadFactor(pbr.baseColorFactor, 4, what + " baseColorFactor", &m.base_color_factor[0]));
  if (pbr.baseColorTexture.index >= 0) {
    const std::string tw = what + " baseColorTexture";
    RETURN_IF_ERROR(CheckTexCoord(pbr.baseColorTexture.texCoord, tw));
    m.base_color_texcoord = pbr.baseColorTexture.texCoord;
    ASSIGN_OR_RETURN(m.base_color_texture,
                     TextureBlob(loaded, pbr.baseColorTexture.index, tw, blobs));
  }
  RETURN_IF_ERROR(
      ReadFactor(gm.emissiveFactor, 3, what + " emissiveFactor", &m.emissive_factor[0]));
  if (gm.emissiveTexture.index >= 0) {
    const std::string tw = what + " emissiveTexture";
    RETURN_IF_ERROR(CheckTexCoord(gm.emissiveTexture.texCoord, tw));
    m.emissive_texcoord = gm.emissiveTexture.texCoord;
    ASSIGN_OR_RETURN(m.emissive_texture, TextureBlob(loaded, gm.emissiveTexture.index, tw, blobs));
  }
  ASSIGN_OR_RETURN(std::optional<double> strength,
                   OptionalNumber(Extension(gm.extensions, "KHR_materials_emissive_strength"),
                                  "emissiveStrength", what + " KHR_materials_emissive_strength"));
  if (strength.has_value()) {
    if (*strength < 0.0) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": emissiveStrength ", *strength, " is negative"));
    }
    m.emissive_strength = static_cast<float>(*strength);
  }
  ASSIGN_OR_RETURN(m.alpha_mode, ParseAlphaMode(gm.alphaMode, what));
  if (!std::isfinite(gm.alphaCutoff) || gm.alphaCutoff < 0.0) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": alphaCutoff ", gm.alphaCutoff, " is not a non-negative number"));
  }
  m.alpha_cutoff = static_cast<float>(gm.alphaCutoff);
  m.double_sided = gm.doubleSided;
  return m;
}

}  // namespace cloudgi::gltf
