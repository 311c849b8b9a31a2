// Targets as the server registers them: decoding, the id check against the
// stored neutral, and the count GetInfo reports.
#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "server/server_impl.h"
#include "server/wire.h"

namespace nfdt::service {
namespace {

bool SameMesh(const Mesh& a, const Mesh& b) {
  return a.positions.rows() == b.positions.rows() &&
         a.positions == b.positions && a.faces == b.faces;
}

}  // namespace

absl::StatusOr<RetargetServer::Impl::Registered> RetargetServer::Impl::Register(
    const Mesh& neutral, const TargetOptions& options) {
  const std::string expected = Engine::TargetId(neutral, options);
  const bool had = engine_->HasTarget(expected);
  NFDT_ASSIGN_OR_RETURN(std::string id,
                        engine_->RegisterTarget(neutral, options));
  // Ids are 64-bit content hashes: a resident id must hold this very mesh,
  // or its answers would be another character's.
  absl::StatusOr<Mesh> stored = engine_->TargetNeutral(id);
  if (stored.ok() && !SameMesh(*stored, neutral)) {
    return absl::InternalError(absl::StrCat(
        "target id ", id,
        " is held by another neutral (a content-hash collision); this target "
        "cannot be registered on this server"));
  }
  {
    std::lock_guard<std::mutex> lock(targets_mu_);
    target_ids_.insert(id);
  }
  return Registered{id, had && id == expected};
}

int RetargetServer::Impl::RegisteredTargets() {
  std::lock_guard<std::mutex> lock(targets_mu_);
  for (auto it = target_ids_.begin(); it != target_ids_.end();) {
    it = engine_->HasTarget(*it) ? std::next(it) : target_ids_.erase(it);
  }
  return static_cast<int>(target_ids_.size());
}

absl::StatusOr<std::string> RetargetServer::Impl::ResolveTarget(
    const std::string* target_id, const TargetReadingFields& reading,
    const std::string* neutral_draco, const std::vector<uint32_t>& face_sizes) {
  if (target_id != nullptr) {
    if (!face_sizes.empty()) {
      return absl::InvalidArgumentError(
          "neutral_face_sizes belong to an inline neutral_draco, not to a "
          "target_id");
    }
    if (!engine_->HasTarget(*target_id)) {
      return absl::NotFoundError(absl::StrCat(
          "target ", Echo(*target_id),
          " is not registered here (unknown or evicted): register it again"));
    }
    return *target_id;
  }
  if (neutral_draco != nullptr) {
    NFDT_ASSIGN_OR_RETURN(
        Mesh neutral, DecodeNeutral(*neutral_draco, face_sizes,
                                    options_.max_vertices, "neutral_draco"));
    NFDT_ASSIGN_OR_RETURN(TargetOptions target_options,
                          DecodeTargetReading(reading));
    NFDT_ASSIGN_OR_RETURN(Registered registered,
                          Register(neutral, target_options));
    return registered.id;
  }
  return absl::InvalidArgumentError(
      "no target: set target_id or neutral_draco");
}

}  // namespace nfdt::service
