// RAII over PROJ's context and transformation handles, shared by geo's .cc files (internal: the
// public geo headers stay free of proj.h).
#pragma once

#include <memory>
#include <string>

#include <absl/status/status.h>
#include <absl/strings/str_cat.h>
#include <proj.h>

namespace hivt::geo {

struct ProjContextDeleter {
  void operator()(PJ_CONTEXT* context) const { proj_context_destroy(context); }
};
struct ProjDeleter {
  void operator()(PJ* pj) const { proj_destroy(pj); }
};
using ProjContextPtr = std::unique_ptr<PJ_CONTEXT, ProjContextDeleter>;
using ProjPtr = std::unique_ptr<PJ, ProjDeleter>;

// A context whose errors come back as Status only: PROJ's stderr logging would duplicate them.
inline ProjContextPtr CreateQuietProjContext() {
  ProjContextPtr context(proj_context_create());
  if (context != nullptr) proj_log_level(context.get(), PJ_LOG_NONE);
  return context;
}

// `what` with the context's last PROJ error, as an InternalError.
inline absl::Status ProjError(PJ_CONTEXT* context, const std::string& what) {
  const int err = proj_context_errno(context);
  return absl::InternalError(absl::StrCat(
      what, ": ", err != 0 ? proj_context_errno_string(context, err) : "no PROJ error code"));
}

}  // namespace hivt::geo
