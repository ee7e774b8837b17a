#include "common/gltf_load.h"

#include <sys/stat.h>

#include <cctype>
#include <climits>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <fstream>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/string_view.h"
#include "common/status_macros.h"

namespace cloudgi::gltf {
namespace {

// State shared with tinygltf's file-system callbacks. tinygltf hands them the URI joined to the
// base directory (and, as a fallback, to "."), so the callbacks see only full paths: they accept
// a path only if it is `root_prefix` + a relative URI without ".." that stays inside after
// resolving symlinks.
struct FsContext {
  std::string root_prefix;  // realpath of the scene folder, ending in '/'
  std::string refusal;      // first refused URI, with the reason
};

// State for the image callback: the model being filled (buffers and bufferViews are parsed
// before images), so bufferView images can be bounds-checked before their bytes are touched.
struct ImageContext {
  const tinygltf::Model* model = nullptr;
};

std::string RealPath(const std::string& path) {
  char buf[PATH_MAX];
  if (realpath(path.c_str(), buf) == nullptr) return "";
  return buf;
}

bool IsRegularFile(const std::string& path) {
  struct stat st;
  return stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

// Returns true if `path` may be opened. Records the first refusal (paths outside the folder)
// so the import error can name the URI; paths that merely do not exist are not refusals.
bool Allowed(FsContext* ctx, const std::string& path) {
  if (path.compare(0, ctx->root_prefix.size(), ctx->root_prefix) != 0) {
    return false;  // tinygltf's "./<uri>" fallback: relative to the working directory, never
  }
  const std::string uri = path.substr(ctx->root_prefix.size());
  std::string reason;
  if (uri.empty()) {
    reason = "it is empty";
  } else if (uri[0] == '/') {
    reason = "absolute paths are not allowed";
  } else {
    for (absl::string_view part : absl::StrSplit(uri, '/')) {
      if (part == "..") reason = "'..' components are not allowed";
    }
  }
  if (reason.empty() && IsRegularFile(path)) {
    const std::string real = RealPath(path);
    if (real.compare(0, ctx->root_prefix.size(), ctx->root_prefix) != 0) {
      reason = "it resolves (through a symlink) outside the scene folder";
    }
  }
  if (reason.empty()) return true;
  if (ctx->refusal.empty()) {
    ctx->refusal = absl::StrCat("external URI '", uri, "' refused: ", reason,
                                " (URIs must stay inside the scene file's folder)");
  }
  return false;
}

bool FsFileExists(const std::string& path, void* user) {
  auto* ctx = static_cast<FsContext*>(user);
  return Allowed(ctx, path) && IsRegularFile(path);
}

// No "~" or environment expansion: the path is used as written.
std::string FsExpandFilePath(const std::string& path, void*) { return path; }

absl::StatusOr<std::vector<unsigned char>> ReadFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) return absl::NotFoundError(absl::StrCat(path, ": cannot open: ", std::strerror(errno)));
  const std::streamoff size = in.tellg();
  if (size < 0) return absl::InvalidArgumentError(absl::StrCat(path, ": cannot read its size"));
  if (static_cast<uint64_t>(size) > kMaxGltfFileBytes) {
    return absl::ResourceExhaustedError(
        absl::StrCat(path, ": ", size, " bytes is over the limit of ", kMaxGltfFileBytes));
  }
  std::vector<unsigned char> bytes(static_cast<size_t>(size));
  in.seekg(0);
  if (size > 0 && !in.read(reinterpret_cast<char*>(bytes.data()), size)) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": read failed"));
  }
  return bytes;
}

bool FsReadWholeFile(std::vector<unsigned char>* out, std::string* err, const std::string& path,
                     void* user) {
  auto* ctx = static_cast<FsContext*>(user);
  if (!Allowed(ctx, path)) {
    if (err) *err += ctx->refusal;
    return false;
  }
  absl::StatusOr<std::vector<unsigned char>> bytes = ReadFileBytes(path);
  if (!bytes.ok()) {
    if (err) *err += std::string(bytes.status().message());
    return false;
  }
  *out = *std::move(bytes);
  return true;
}

bool FsWriteWholeFile(std::string* err, const std::string&, const std::vector<unsigned char>&,
                      void*) {
  if (err) *err += "writing files is disabled during import";
  return false;
}

std::string ImageLabel(const tinygltf::Image& image, int index) {
  return image.name.empty() ? absl::StrCat("image ", index)
                            : absl::StrCat("image ", index, " '", image.name, "'");
}

// Keeps the encoded bytes instead of decoding (design §2: textures are decoded server-side,
// after their header's dimensions pass the limits).
bool KeepEncodedImage(tinygltf::Image* image, const int index, std::string* err, std::string*, int,
                      int, const unsigned char* bytes, int size, void* user) {
  const auto* ctx = static_cast<const ImageContext*>(user);
  if (image->bufferView >= 0) {
    // tinygltf does not check the view against its buffer before calling us.
    const tinygltf::BufferView& view = ctx->model->bufferViews[image->bufferView];
    const tinygltf::Buffer& buffer = ctx->model->buffers[view.buffer];
    if (view.byteOffset > buffer.data.size() ||
        view.byteLength > buffer.data.size() - view.byteOffset) {
      if (err) {
        *err +=
            absl::StrCat(ImageLabel(*image, index), ": bufferView ", image->bufferView, " (offset ",
                         view.byteOffset, ", length ", view.byteLength, ") exceeds buffer ",
                         view.buffer, " (", buffer.data.size(), " bytes)\n");
      }
      return false;
    }
  }
  static constexpr unsigned char kPng[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  static constexpr unsigned char kJpeg[3] = {0xff, 0xd8, 0xff};
  if (size >= 8 && std::memcmp(bytes, kPng, 8) == 0) {
    image->mimeType = "image/png";
  } else if (size >= 3 && std::memcmp(bytes, kJpeg, 3) == 0) {
    image->mimeType = "image/jpeg";
  } else {
    if (err) *err += absl::StrCat(ImageLabel(*image, index), ": not a PNG or JPEG image\n");
    return false;
  }
  image->image.assign(bytes, bytes + size);
  image->as_is = true;
  return true;
}

bool IsGlb(const std::vector<unsigned char>& bytes) {
  return bytes.size() >= 4 && std::memcmp(bytes.data(), "glTF", 4) == 0;
}

// tinygltf quotes whole data URIs in some messages: elide the base64 payloads and cap the length
// so an error stays one readable line.
std::string Shorten(const std::string& text) {
  const std::string kMarker = "base64,";
  constexpr size_t kMaxLength = 4000;
  std::string out;
  size_t pos = 0;
  while (pos < text.size() && out.size() < kMaxLength) {
    const size_t hit = text.find(kMarker, pos);
    if (hit == std::string::npos) {
      out.append(text, pos, std::string::npos);
      break;
    }
    out.append(text, pos, hit + kMarker.size() - pos);
    size_t end = hit + kMarker.size();
    while (end < text.size() && (std::isalnum(static_cast<unsigned char>(text[end])) ||
                                 text[end] == '+' || text[end] == '/' || text[end] == '=')) {
      ++end;
    }
    if (end - (hit + kMarker.size()) > 16)
      out += "...";
    else
      out.append(text, hit + kMarker.size(), end - hit - kMarker.size());
    pos = end;
  }
  if (out.size() > kMaxLength) out = out.substr(0, kMaxLength) + "...";
  while (!out.empty() && (out.back() == '\n' || out.back() == ' ')) out.pop_back();
  return out;
}

std::string ParentDir(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

}  // namespace

absl::StatusOr<LoadedModel> LoadModel(const std::string& path) {
  ASSIGN_OR_RETURN(std::vector<unsigned char> bytes, ReadFileBytes(path));
  if (bytes.empty()) return absl::InvalidArgumentError(absl::StrCat(path, ": the file is empty"));
  FsContext fs_ctx;
  fs_ctx.root_prefix = RealPath(ParentDir(path));
  if (fs_ctx.root_prefix.empty()) {
    return absl::NotFoundError(absl::StrCat(path, ": cannot resolve the scene folder"));
  }
  if (fs_ctx.root_prefix.back() != '/') fs_ctx.root_prefix += '/';

  LoadedModel loaded;
  tinygltf::Model& model = loaded.model;
  ImageContext image_ctx{&model};
  tinygltf::TinyGLTF loader;
  loader.SetFsCallbacks(
      {&FsFileExists, &FsExpandFilePath, &FsReadWholeFile, &FsWriteWholeFile, &fs_ctx});
  loader.SetImageLoader(&KeepEncodedImage, &image_ctx);
  // The base directory is the resolved folder, so every candidate path tinygltf builds starts
  // with root_prefix exactly when it is the scene folder's.
  const std::string base_dir = fs_ctx.root_prefix;
  std::string err, warn;
  bool ok = false;
  try {
    if (IsGlb(bytes)) {
      ok = loader.LoadBinaryFromMemory(&model, &err, &warn, bytes.data(),
                                       static_cast<unsigned int>(bytes.size()), base_dir);
    } else {
      ok = loader.LoadASCIIFromString(&model, &err, &warn,
                                      reinterpret_cast<const char*>(bytes.data()),
                                      static_cast<unsigned int>(bytes.size()), base_dir);
    }
  } catch (const std::exception& e) {
    // tinygltf may throw on some malformed input (e.g. an empty data URI); that is a bad file.
    ok = false;
    err += absl::StrCat("exception while parsing: ", e.what());
  }
  if (!fs_ctx.refusal.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": ", fs_ctx.refusal));
  }
  if (!ok) {
    std::string message = absl::StrCat(path, ": cannot parse glTF: ", Shorten(err));
    if (!warn.empty()) absl::StrAppend(&message, " (warnings: ", Shorten(warn), ")");
    return absl::InvalidArgumentError(message);
  }
  loaded.warnings = Shorten(warn);
  return loaded;
}

}  // namespace cloudgi::gltf
