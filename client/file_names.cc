#include "client/file_names.h"

#include <cctype>
#include <set>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "common/digest.h"

namespace cloudgi {
namespace {

// Longest stem we produce: leaves room for "~NNN" and ".exr" under a 255-byte file name.
constexpr size_t kMaxStem = 200;

bool IsSafeChar(unsigned char c) {
  return std::isalnum(c) != 0 || c == '.' || c == '_' || c == '-';
}

}  // namespace

std::string FileSafeId(const std::string& id) {
  static constexpr char kHex[] = "0123456789ABCDEF";
  std::string out;
  for (size_t i = 0; i < id.size(); ++i) {
    const auto c = static_cast<unsigned char>(id[i]);
    if (c == '/') {
      out += "__";
    } else if (IsSafeChar(c) && !(i == 0 && c == '.')) {
      out += static_cast<char>(c);
    } else {
      out += '%';
      out += kHex[c >> 4];
      out += kHex[c & 15];
    }
  }
  if (out.empty()) out = "%00";  // the empty id still needs a visible, unique-ish name
  if (out.size() > kMaxStem) {
    // Keep a readable prefix; the digest of the whole id keeps distinct ids distinct.
    out = absl::StrCat(out.substr(0, kMaxStem - 17), "~", Sha256Hex(id).substr(0, 16));
  }
  return out;
}

std::map<std::string, std::string> AssignFileStems(const std::vector<std::string>& ids) {
  std::map<std::string, std::string> stems;
  std::set<std::string> taken;  // lower-cased stems already handed out
  for (const std::string& id : ids) {
    if (stems.count(id) != 0) continue;
    const std::string base = FileSafeId(id);
    std::string stem = base;
    for (int n = 2; taken.count(absl::AsciiStrToLower(stem)) != 0; ++n) {
      stem = absl::StrCat(base, "~", n);
    }
    taken.insert(absl::AsciiStrToLower(stem));
    stems[id] = stem;
  }
  return stems;
}

}  // namespace cloudgi
