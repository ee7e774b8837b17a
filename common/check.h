// CHECK for programmer bugs only (design §7): prints where and aborts. Never for request data,
// which gets an absl::Status. (Debian 12's abseil 20220623 predates absl/log.)
#ifndef CLOUDGI_COMMON_CHECK_H_
#define CLOUDGI_COMMON_CHECK_H_

#include <cstdio>
#include <cstdlib>

#define CHECK(cond)                                                              \
  do {                                                                           \
    if (!(cond)) {                                                               \
      std::fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
      std::abort();                                                              \
    }                                                                            \
  } while (0)

#define CHECK_OK(expr)                                                                  \
  do {                                                                                  \
    const auto& _cloudgi_check_st = (expr);                                             \
    if (!_cloudgi_check_st.ok()) {                                                      \
      std::fprintf(stderr, "%s:%d: CHECK_OK failed: %s\n", __FILE__, __LINE__,          \
                   std::string(_cloudgi_check_st.ToString()).c_str());                  \
      std::abort();                                                                     \
    }                                                                                   \
  } while (0)

#endif  // CLOUDGI_COMMON_CHECK_H_
