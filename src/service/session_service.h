// Planner sessions: PredictionService.StreamForecasts (proto/hivt/v1/session.proto, docs/api.md
// section 5). A session keeps its tracks' histories (scene::TrackHistories) and its mode ids
// (scene::ModeIdTracker); every frame becomes one scene of the shared dynamic batcher, so
// sessions and Predict calls batch together. At most one frame per session is forecast at a
// time and at most one waits: a newer frame replaces the waiting one (its observations are kept,
// the next answer counts it as skipped).
#pragma once

#include <cstdint>
#include <string>
#include <unordered_set>

#include <absl/status/status.h>
#include <grpcpp/support/server_callback.h>

#include "common/mutex.h"
#include "hivt/v1/prediction_service.grpc.pb.h"
#include "scene/validation.h"
#include "service/session_options.h"
#include "serving/dynamic_batcher.h"
#include "serving/metrics.h"
#include "serving/scheduler.h"

namespace hivt::map {
class HdMapStore;
class RegionDirectory;
}  // namespace hivt::map

namespace hivt::service {

// Owns the open sessions' count and the drain; StreamForecasts makes one reactor per stream.
// Thread-safe. Must outlive every session it opened: the server destroys it after gRPC's
// Shutdown has returned.
class SessionService {
 public:
  // `hd_maps` parses a session's inline map once at its open (may be null: no HD maps);
  // `regions` settles a session's frame (may be null: no regions configured).
  SessionService(const SessionOptions& options, serving::DynamicBatcher& batcher,
                 map::HdMapStore* hd_maps, serving::Scheduler& cpu,
                 const scene::ValidationLimits& limits, serving::Metrics& metrics,
                 map::RegionDirectory* regions = nullptr);
  SessionService(const SessionService&) = delete;
  SessionService& operator=(const SessionService&) = delete;
  ~SessionService();

  grpc::ServerBidiReactor<v1::SessionRequest, v1::SessionResponse>* Open(
      grpc::CallbackServerContext* context);

  // Every session answers the frame it is forecasting, then ends UNAVAILABLE (shutting_down);
  // new streams are refused the same way. Idempotent.
  void BeginDrain();

  int ActiveSessions() const;

 private:
  class Session;
  friend class Session;
  // Counts a session in; false (and nothing counted) at the limit or while draining.
  bool Admit(Session* session, absl::Status* refusal);
  void Release(Session* session);

  const SessionOptions options_;
  serving::DynamicBatcher& batcher_;
  map::HdMapStore* const hd_maps_;
  serving::Scheduler& cpu_;
  const scene::ValidationLimits limits_;
  serving::Metrics& metrics_;
  map::RegionDirectory* const regions_;

  mutable hivt::Mutex mu_;
  std::unordered_set<Session*> sessions_ ABSL_GUARDED_BY(mu_);
  bool draining_ ABSL_GUARDED_BY(mu_) = false;
};

}  // namespace hivt::service
