// Status helpers shared by every library: early return on error, unwrap a StatusOr.
#pragma once

#include <utility>

#include <absl/status/status.h>
#include <absl/status/statusor.h>

#define HIVT_STATUS_CONCAT_INNER(a, b) a##b
#define HIVT_STATUS_CONCAT(a, b) HIVT_STATUS_CONCAT_INNER(a, b)

// Returns the status from the current function when `expr` is not OK.
#define HIVT_RETURN_IF_ERROR(expr)               \
  do {                                           \
    ::absl::Status hivt_status_ = (expr);        \
    if (!hivt_status_.ok()) return hivt_status_; \
  } while (false)

// `HIVT_ASSIGN_OR_RETURN(T value, Expr());` declares/assigns `value` or returns the error.
#define HIVT_ASSIGN_OR_RETURN(lhs, expr) \
  HIVT_ASSIGN_OR_RETURN_IMPL(HIVT_STATUS_CONCAT(hivt_statusor_, __LINE__), lhs, expr)
// `statusor` names a variable and `lhs` may be a declaration: neither can be parenthesised.
// NOLINTBEGIN(bugprone-macro-parentheses)
#define HIVT_ASSIGN_OR_RETURN_IMPL(statusor, lhs, expr)    \
  auto statusor = (expr);                                  \
  if (!statusor.ok()) return std::move(statusor).status(); \
  lhs = *std::move(statusor)
// NOLINTEND(bugprone-macro-parentheses)
