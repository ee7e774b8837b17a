// Status propagation helpers for absl::Status / absl::StatusOr.
#ifndef CLOUDGI_COMMON_STATUS_MACROS_H_
#define CLOUDGI_COMMON_STATUS_MACROS_H_

#include "absl/status/status.h"
#include "absl/status/statusor.h"

#define CLOUDGI_CONCAT_INNER_(a, b) a##b
#define CLOUDGI_CONCAT_(a, b) CLOUDGI_CONCAT_INNER_(a, b)

// Returns from the enclosing function if `expr` yields a non-OK absl::Status.
#define RETURN_IF_ERROR(expr)                    \
  do {                                           \
    const ::absl::Status _cloudgi_st = (expr);   \
    if (!_cloudgi_st.ok()) return _cloudgi_st;   \
  } while (0)

// `ASSIGN_OR_RETURN(auto x, F())` declares/assigns x from a StatusOr or returns its error.
#define ASSIGN_OR_RETURN(lhs, expr) \
  ASSIGN_OR_RETURN_IMPL_(CLOUDGI_CONCAT_(_cloudgi_sor_, __LINE__), lhs, expr)
#define ASSIGN_OR_RETURN_IMPL_(tmp, lhs, expr) \
  auto tmp = (expr);                           \
  if (!tmp.ok()) return std::move(tmp).status(); \
  lhs = std::move(tmp).value()

#endif  // CLOUDGI_COMMON_STATUS_MACROS_H_
