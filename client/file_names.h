// File-safe names for model ids (design §4): the lightmap of model "a/b" is written as
// "a__b.exr". Ids are editor-chosen strings (glTF node paths), so they may hold any UTF-8.
#ifndef CLOUDGI_CLIENT_FILE_NAMES_H_
#define CLOUDGI_CLIENT_FILE_NAMES_H_

#include <map>
#include <string>
#include <vector>

namespace cloudgi {

// '/' -> "__"; bytes outside [A-Za-z0-9._-] (and a leading '.', so no name is hidden or "..")
// -> "%XX" (uppercase hex of each UTF-8 byte). Over-long results are shortened and given a
// digest suffix so every name fits a file system's 255-byte limit with room for an extension.
std::string FileSafeId(const std::string& id);

// File stems (no extension) for `ids`, in the order given: FileSafeId, and names that collide
// case-insensitively (macOS/Windows file systems) get "~2", "~3", ... in that order. Callers
// pass ids sorted so the assignment is stable across runs.
std::map<std::string, std::string> AssignFileStems(const std::vector<std::string>& ids);

}  // namespace cloudgi

#endif  // CLOUDGI_CLIENT_FILE_NAMES_H_
