#include "common/gltf_accessors.h"

#include <algorithm>
#include <bit>
#include <cstring>
#include <string>

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"

namespace cloudgi::gltf {
namespace {

static_assert(std::endian::native == std::endian::little,
              "glTF buffers are little-endian; the accessor reader copies them as they are");

int ComponentSize(int component_type) {
  switch (component_type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
      return 1;
    case TINYGLTF_COMPONENT_TYPE_SHORT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
      return 2;
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
    case TINYGLTF_COMPONENT_TYPE_FLOAT:
      return 4;
    default:
      return 0;  // INT and DOUBLE are not valid accessor component types in glTF 2.0
  }
}

int ComponentCount(int type) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR:
      return 1;
    case TINYGLTF_TYPE_VEC2:
      return 2;
    case TINYGLTF_TYPE_VEC3:
      return 3;
    case TINYGLTF_TYPE_VEC4:
      return 4;
    default:
      return 0;
  }
}

const char* TypeName(int type) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR:
      return "SCALAR";
    case TINYGLTF_TYPE_VEC2:
      return "VEC2";
    case TINYGLTF_TYPE_VEC3:
      return "VEC3";
    case TINYGLTF_TYPE_VEC4:
      return "VEC4";
    default:
      return "a matrix or unknown type";
  }
}

template <typename T>
T Load(const unsigned char* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

float FloatComponent(const unsigned char* p, int component_type, bool normalized) {
  switch (component_type) {
    case TINYGLTF_COMPONENT_TYPE_FLOAT:
      return Load<float>(p);
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
      return normalized ? Load<uint8_t>(p) / 255.0f : Load<uint8_t>(p);
    case TINYGLTF_COMPONENT_TYPE_BYTE:
      return normalized ? std::max(Load<int8_t>(p) / 127.0f, -1.0f) : Load<int8_t>(p);
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
      return normalized ? Load<uint16_t>(p) / 65535.0f : Load<uint16_t>(p);
    case TINYGLTF_COMPONENT_TYPE_SHORT:
      return normalized ? std::max(Load<int16_t>(p) / 32767.0f, -1.0f) : Load<int16_t>(p);
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
      return normalized ? static_cast<float>(Load<uint32_t>(p) / 4294967295.0)
                        : static_cast<float>(Load<uint32_t>(p));
    default:
      return 0.0f;  // unreachable: the component type was validated
  }
}

uint32_t IndexComponent(const unsigned char* p, int component_type) {
  switch (component_type) {
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
      return Load<uint8_t>(p);
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
      return Load<uint16_t>(p);
    default:
      return Load<uint32_t>(p);
  }
}

std::string AccessorLabel(const tinygltf::Accessor& a, int index) {
  return a.name.empty() ? absl::StrCat("accessor ", index)
                        : absl::StrCat("accessor ", index, " '", a.name, "'");
}

// Bytes [offset, offset + stride * (count - 1) + elem_size) of bufferView `view_index`, checked
// against the view and the view against its buffer. `label` names the accessor (and part).
absl::StatusOr<const unsigned char*> ViewRange(const tinygltf::Model& model, int view_index,
                                               uint64_t offset, uint64_t count, uint64_t elem_size,
                                               uint64_t stride, const std::string& label) {
  if (view_index < 0 || static_cast<size_t>(view_index) >= model.bufferViews.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat(label, ": bufferView ", view_index, " does not exist"));
  }
  const tinygltf::BufferView& view = model.bufferViews[view_index];
  if (view.buffer < 0 || static_cast<size_t>(view.buffer) >= model.buffers.size()) {
    return absl::InvalidArgumentError(absl::StrCat(label, ": bufferView ", view_index,
                                                   " refers to missing buffer ", view.buffer));
  }
  const std::vector<unsigned char>& data = model.buffers[view.buffer].data;
  if (view.byteOffset > data.size() || view.byteLength > data.size() - view.byteOffset) {
    return absl::InvalidArgumentError(absl::StrCat(
        label, ": bufferView ", view_index, " (offset ", view.byteOffset, ", length ",
        view.byteLength, ") exceeds buffer ", view.buffer, " (", data.size(), " bytes)"));
  }
  // count <= kMaxAccessorCount and stride <= 255, so none of this overflows 64 bits.
  const uint64_t end = offset + stride * (count - 1) + elem_size;
  if (end > view.byteLength) {
    return absl::InvalidArgumentError(absl::StrCat(label, ": ", count, " elements of ", elem_size,
                                                   " bytes at stride ", stride, " from offset ",
                                                   offset, " need ", end, " bytes, but bufferView ",
                                                   view_index, " has ", view.byteLength));
  }
  return data.data() + view.byteOffset + offset;
}

// Validates the accessor's shape; returns it.
absl::StatusOr<const tinygltf::Accessor*> CheckedAccessor(const tinygltf::Model& model, int index,
                                                          int type, const std::string& what) {
  if (index < 0 || static_cast<size_t>(index) >= model.accessors.size()) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": accessor ", index, " does not exist"));
  }
  const tinygltf::Accessor& a = model.accessors[index];
  const std::string label = absl::StrCat(what, ": ", AccessorLabel(a, index));
  if (a.type != type) {
    return absl::InvalidArgumentError(
        absl::StrCat(label, " is ", TypeName(a.type), ", expected ", TypeName(type)));
  }
  if (ComponentSize(a.componentType) == 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(label, ": invalid componentType ", a.componentType));
  }
  if (a.count == 0 || a.count > kMaxAccessorCount) {
    return absl::InvalidArgumentError(
        absl::StrCat(label, ": count ", a.count, " is outside [1, ", kMaxAccessorCount, "]"));
  }
  return &a;
}

// Reads the accessor's elements, converting each component with `convert`.
template <typename T, typename Convert>
absl::StatusOr<std::vector<T>> ReadAccessor(const tinygltf::Model& model, int index, int type,
                                            const std::string& what, Convert convert) {
  ASSIGN_OR_RETURN(const tinygltf::Accessor* a, CheckedAccessor(model, index, type, what));
  const std::string label = absl::StrCat(what, ": ", AccessorLabel(*a, index));
  const int comps = ComponentCount(type);
  const uint64_t comp_size = ComponentSize(a->componentType);
  const uint64_t elem_size = comp_size * comps;
  std::vector<T> out(a->count * comps, T{});  // no bufferView: zeros (glTF spec)
  if (a->bufferView >= 0) {
    const uint64_t view_stride = static_cast<size_t>(a->bufferView) < model.bufferViews.size()
                                     ? model.bufferViews[a->bufferView].byteStride
                                     : 0;
    const uint64_t stride = view_stride == 0 ? elem_size : view_stride;
    if (stride < elem_size || stride > 252) {
      return absl::InvalidArgumentError(
          absl::StrCat(label, ": byteStride ", stride, " is outside [", elem_size, ", 252]"));
    }
    ASSIGN_OR_RETURN(const unsigned char* base, ViewRange(model, a->bufferView, a->byteOffset,
                                                          a->count, elem_size, stride, label));
    for (size_t i = 0; i < a->count; ++i) {
      for (int c = 0; c < comps; ++c)
        out[i * comps + c] = convert(base + i * stride + c * comp_size);
    }
  }
  if (!a->sparse.isSparse) return out;
  // Sparse substitution: `count` tightly packed indices and values replace dense elements.
  const auto& sparse = a->sparse;
  const uint64_t index_size = ComponentSize(sparse.indices.componentType);
  if (sparse.count <= 0 || static_cast<size_t>(sparse.count) > a->count || index_size == 0 ||
      sparse.indices.componentType == TINYGLTF_COMPONENT_TYPE_BYTE ||
      sparse.indices.componentType == TINYGLTF_COMPONENT_TYPE_SHORT ||
      sparse.indices.componentType == TINYGLTF_COMPONENT_TYPE_FLOAT ||
      sparse.indices.byteOffset < 0 || sparse.values.byteOffset < 0) {
    return absl::InvalidArgumentError(absl::StrCat(label, ": invalid sparse section (count ",
                                                   sparse.count, ", index componentType ",
                                                   sparse.indices.componentType, ")"));
  }
  ASSIGN_OR_RETURN(
      const unsigned char* indices,
      ViewRange(model, sparse.indices.bufferView, sparse.indices.byteOffset, sparse.count,
                index_size, index_size, absl::StrCat(label, " sparse indices")));
  ASSIGN_OR_RETURN(
      const unsigned char* values,
      ViewRange(model, sparse.values.bufferView, sparse.values.byteOffset, sparse.count, elem_size,
                elem_size, absl::StrCat(label, " sparse values")));
  for (int k = 0; k < sparse.count; ++k) {
    const uint32_t target = IndexComponent(indices + k * index_size, sparse.indices.componentType);
    if (target >= a->count) {
      return absl::InvalidArgumentError(absl::StrCat(label, ": sparse index ", k, " = ", target,
                                                     " is out of range (count ", a->count, ")"));
    }
    for (int c = 0; c < comps; ++c) {
      out[target * comps + c] = convert(values + k * elem_size + c * comp_size);
    }
  }
  return out;
}

}  // namespace

absl::StatusOr<std::vector<float>> ReadFloatAccessor(const tinygltf::Model& model, int index,
                                                     int type, absl::string_view what) {
  if (index < 0 || static_cast<size_t>(index) >= model.accessors.size()) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": accessor ", index, " does not exist"));
  }
  const tinygltf::Accessor& a = model.accessors[index];
  const int component_type = a.componentType;
  const bool normalized = a.normalized;
  return ReadAccessor<float>(model, index, type, std::string(what),
                             [component_type, normalized](const unsigned char* p) {
                               return FloatComponent(p, component_type, normalized);
                             });
}

absl::StatusOr<std::vector<uint32_t>> ReadIndexAccessor(const tinygltf::Model& model, int index,
                                                        absl::string_view what) {
  if (index < 0 || static_cast<size_t>(index) >= model.accessors.size()) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": accessor ", index, " does not exist"));
  }
  const tinygltf::Accessor& a = model.accessors[index];
  const int component_type = a.componentType;
  if (component_type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE &&
      component_type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
      component_type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": ", AccessorLabel(a, index),
                                                   ": index componentType ", component_type,
                                                   " is not an unsigned byte, short or int"));
  }
  return ReadAccessor<uint32_t>(
      model, index, TINYGLTF_TYPE_SCALAR, std::string(what),
      [component_type](const unsigned char* p) { return IndexComponent(p, component_type); });
}

}  // namespace cloudgi::gltf
