// For the benchmarks' smoke tests: runs a benchmark binary and parses the JSON it prints.
#ifndef CLOUDGI_BENCH_RUN_JSON_H_
#define CLOUDGI_BENCH_RUN_JSON_H_

#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>

namespace cloudgi::bench {

// Runs `binary flags` (stderr dropped); `*status` gets pclose's status. Returns the document,
// {"unparsed": text} when stdout was not JSON, or null when the binary could not be started.
inline nlohmann::json RunJson(const std::string& binary, const std::string& flags, int* status) {
  const std::string command = binary + " " + flags + " 2>/dev/null";
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return nullptr;
  std::string text;
  char buf[4096];
  for (size_t n; (n = fread(buf, 1, sizeof buf, pipe)) > 0;) text.append(buf, n);
  *status = pclose(pipe);
  nlohmann::json doc = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (doc.is_discarded()) return {{"unparsed", text}};
  return doc;
}

}  // namespace cloudgi::bench

#endif  // CLOUDGI_BENCH_RUN_JSON_H_
