#include "common/gltf_values.h"

#include <cmath>

#include "absl/strings/str_cat.h"

namespace cloudgi::gltf {

std::string MakeUnique(const std::string& base, std::set<std::string>* used) {
  std::string id = base;
  for (int k = 2; used->count(id) != 0; ++k) id = absl::StrCat(base, "#", k);
  used->insert(id);
  return id;
}

absl::StatusOr<std::optional<double>> OptionalNumber(const tinygltf::Value& obj,
                                                     const std::string& key,
                                                     absl::string_view what) {
  if (!obj.IsObject() || !obj.Has(key)) return std::nullopt;
  const tinygltf::Value& v = obj.Get(key);
  if (!v.IsNumber() || !std::isfinite(v.GetNumberAsDouble())) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": '", key, "' must be a finite number"));
  }
  return v.GetNumberAsDouble();
}

absl::StatusOr<std::optional<bool>> OptionalBool(const tinygltf::Value& obj, const std::string& key,
                                                 absl::string_view what) {
  if (!obj.IsObject() || !obj.Has(key)) return std::nullopt;
  const tinygltf::Value& v = obj.Get(key);
  if (!v.IsBool()) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": '", key, "' must be true or false"));
  }
  return v.Get<bool>();
}

absl::StatusOr<std::optional<glm::vec3>> OptionalVec3(const tinygltf::Value& obj,
                                                      const std::string& key,
                                                      absl::string_view what) {
  if (!obj.IsObject() || !obj.Has(key)) return std::nullopt;
  const tinygltf::Value& v = obj.Get(key);
  const auto bad = [&] {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": '", key, "' must be an array of 3 finite numbers"));
  };
  if (!v.IsArray() || v.ArrayLen() != 3) return bad();
  glm::vec3 out;
  for (int i = 0; i < 3; ++i) {
    const tinygltf::Value& e = v.Get(i);
    if (!e.IsNumber() || !std::isfinite(e.GetNumberAsDouble())) return bad();
    out[i] = static_cast<float>(e.GetNumberAsDouble());
  }
  return out;
}

const tinygltf::Value& Extension(const tinygltf::ExtensionMap& extensions,
                                 const std::string& name) {
  static const tinygltf::Value* const kNull = new tinygltf::Value();
  auto it = extensions.find(name);
  return it == extensions.end() ? *kNull : it->second;
}

}  // namespace cloudgi::gltf
