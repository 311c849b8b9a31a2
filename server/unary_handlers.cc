// GetInfo, RegisterTarget and TransferBlendshapes. Each admits the call on
// the callback thread, then runs its heavy part on the registration executor
// (or answers UNAVAILABLE at once when that is full) and finishes from there.
#include <algorithm>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "core/base/version.h"
#include "core/io/draco_codec.h"
#include "server/grpc_status.h"
#include "server/server_impl.h"
#include "server/wire.h"

namespace nfdt::service {
namespace {

absl::Status CheckSize(size_t bytes, int64_t limit, const char* what) {
  if (bytes > static_cast<size_t>(limit)) {
    return absl::ResourceExhaustedError(
        absl::StrCat(what, " of ", bytes, " bytes, over the limit of ", limit));
  }
  return absl::OkStatus();
}

absl::Status CancelledOrExpired(grpc::CallbackServerContext* context) {
  if (!context->IsCancelled()) return absl::OkStatus();
  return absl::CancelledError("call cancelled or past its deadline");
}

// Rig shapes are transferred in chunks so a cancelled call stops between
// them.
constexpr size_t kShapesPerEngineCall = 8;

}  // namespace

grpc::ServerUnaryReactor* RetargetServer::Impl::GetInfo(
    grpc::CallbackServerContext* context, const v1::GetInfoRequest* request,
    v1::GetInfoResponse* response) {
  const Clock::time_point start = Clock::now();
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  absl::Status s = Guarded("GetInfo", [&]() -> absl::Status {
    NFDT_RETURN_IF_ERROR(Admit(context));
    FillInfo(engine_->info(), response);
    response->set_server_version(NFDT_BUILD_ID);
    v1::ServerLimits* limits = response->mutable_limits();
    limits->set_max_message_bytes(options_.max_message_bytes);
    limits->set_max_vertices(options_.max_vertices);
    limits->set_max_streams(options_.max_streams);
    limits->set_stream_idle_seconds(options_.stream_idle_seconds);
    limits->set_max_batch(options_.max_batch);
    limits->set_max_batch_wait_ms(options_.max_batch_wait_ms);
    limits->set_max_in_flight(options_.max_in_flight);
    limits->set_target_cache_bytes(options_.target_cache_bytes);
    response->set_registered_targets(RegisteredTargets());
    {
      std::lock_guard<std::mutex> lock(streams_mu_);
      response->set_active_streams(active_streams_);
    }
    if (request->include_template_neutral()) {
      NFDT_ASSIGN_OR_RETURN(*response->mutable_template_neutral_draco(),
                            EncodeMeshDraco(engine_->template_rig().neutral,
                                            DracoOptions{/*position_bits=*/0}));
    }
    return absl::OkStatus();
  });
  metrics_.CountRequest("GetInfo", s.code(), Seconds(Clock::now() - start));
  reactor->Finish(ToGrpcStatus(s));
  return reactor;
}

grpc::ServerUnaryReactor* RetargetServer::Impl::RegisterTarget(
    grpc::CallbackServerContext* context,
    const v1::RegisterTargetRequest* request,
    v1::RegisterTargetResponse* response) {
  const Clock::time_point start = Clock::now();
  grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
  auto finish = [this, reactor, start](const absl::Status& s) {
    metrics_.CountRequest("RegisterTarget", s.code(),
                          Seconds(Clock::now() - start));
    reactor->Finish(ToGrpcStatus(s));
  };
  absl::Status admitted = Guarded("RegisterTarget", [&]() -> absl::Status {
    NFDT_RETURN_IF_ERROR(Admit(context));
    return CheckSize(request->ByteSizeLong(), options_.max_message_bytes,
                     "RegisterTarget request");
  });
  if (!admitted.ok()) {
    finish(admitted);
    return reactor;
  }
  // The reactor, context and messages live until Finish: the task owns
  // the call from here on.
  auto task = [this, context, request, response, finish] {
    absl::Status s = Guarded("RegisterTarget", [&]() -> absl::Status {
      NFDT_RETURN_IF_ERROR(CancelledOrExpired(context));
      NFDT_ASSIGN_OR_RETURN(
          Mesh neutral,
          DecodeNeutral(request->neutral_draco(), FaceSizesOf(*request),
                        options_.max_vertices, "neutral_draco"));
      NFDT_ASSIGN_OR_RETURN(TargetOptions target_options,
                            DecodeTargetReading(ReadingOf(*request)));
      NFDT_ASSIGN_OR_RETURN(Registered registered,
                            Register(neutral, target_options));
      response->set_target_id(registered.id);
      response->set_vertices(neutral.num_vertices());
      response->set_already_registered(registered.already_registered);
      absl::StatusOr<std::string> report = engine_->TargetReport(registered.id);
      if (report.ok()) response->set_registration(*report);
      return absl::OkStatus();
    });
    finish(s);
  };
  if (!heavy_->TrySubmit(task)) finish(ExecutorFull(*heavy_));
  return reactor;
}

namespace {

// Writes the shapes a registration-executor task computed, one by one. The
// task finishes the call (status) or hands over the shapes (Deliver); until
// then the reactor stays alive, as gRPC keeps a reactor until Finish.
class ShapeWriter final
    : public grpc::ServerWriteReactor<v1::TransferBlendshapesResponse> {
 public:
  explicit ShapeWriter(Metrics* metrics)
      : metrics_(metrics), start_(Clock::now()) {}
  void Deliver(
      absl::StatusOr<std::vector<v1::TransferBlendshapesResponse>> shapes) {
    std::lock_guard<std::mutex> lock(mu_);
    if (!shapes.ok()) {
      End(shapes.status());
      return;
    }
    shapes_ = *std::move(shapes);
    Next();
  }
  void OnWriteDone(bool ok) override {
    std::lock_guard<std::mutex> lock(mu_);
    if (!ok) {
      End(absl::CancelledError("client went away"));
      return;
    }
    metrics_->CountFrames("TransferBlendshapes", 1);
    Next();
  }
  void OnDone() override { delete this; }

 private:
  void Next() {
    if (next_ >= shapes_.size()) {
      End(absl::OkStatus());
      return;
    }
    StartWrite(&shapes_[next_++]);
  }
  void End(const absl::Status& status) {
    metrics_->CountRequest("TransferBlendshapes", status.code(),
                           Seconds(Clock::now() - start_));
    Finish(ToGrpcStatus(status));
  }
  Metrics* const metrics_;
  const Clock::time_point start_;
  std::mutex mu_;
  std::vector<v1::TransferBlendshapesResponse> shapes_;
  size_t next_ = 0;
};

}  // namespace

grpc::ServerWriteReactor<v1::TransferBlendshapesResponse>*
RetargetServer::Impl::TransferBlendshapes(
    grpc::CallbackServerContext* context,
    const v1::TransferBlendshapesRequest* request) {
  auto* writer = new ShapeWriter(&metrics_);
  absl::Status admitted = Guarded("TransferBlendshapes", [&]() -> absl::Status {
    NFDT_RETURN_IF_ERROR(Admit(context));
    return CheckSize(request->ByteSizeLong(), options_.max_message_bytes,
                     "TransferBlendshapes request");
  });
  if (!admitted.ok()) {
    writer->Deliver(admitted);
    return writer;
  }
  auto task = [this, context, request, writer] {
    std::vector<v1::TransferBlendshapesResponse> out;
    absl::Status s = Guarded("TransferBlendshapes", [&]() -> absl::Status {
      NFDT_RETURN_IF_ERROR(CancelledOrExpired(context));
      NFDT_ASSIGN_OR_RETURN(
          std::string target,
          ResolveTarget(request->target_case() ==
                                v1::TransferBlendshapesRequest::kTargetId
                            ? &request->target_id()
                            : nullptr,
                        ReadingOf(*request),
                        request->target_case() ==
                                v1::TransferBlendshapesRequest::kNeutralDraco
                            ? &request->neutral_draco()
                            : nullptr,
                        FaceSizesOf(*request)));
      std::vector<std::string> names;
      std::vector<Positions> shapes;
      const Rig& rig = engine_->template_rig();
      if (request->shapes().empty()) {
        for (const Blendshape& shape : rig.shapes) {
          names.push_back(shape.name);
          shapes.push_back(shape.positions);
        }
      } else {
        for (int i = 0; i < request->shapes_size(); ++i) {
          const v1::TemplateShape& shape = request->shapes(i);
          const std::string what =
              absl::StrCat("shapes[", i, "] '", Echo(shape.name()), "'");
          if (shape.name().empty()) {
            return absl::InvalidArgumentError(absl::StrCat(what, ": no name"));
          }
          NFDT_RETURN_IF_ERROR(Guarded(what, [&]() -> absl::Status {
            NFDT_ASSIGN_OR_RETURN(
                Positions p,
                DecodeTemplatePositions(shape.positions_draco(),
                                        v1::FRAME_ENCODING_ABSOLUTE,
                                        rig.neutral.positions, what));
            shapes.push_back(std::move(p));
            return absl::OkStatus();
          }));
          names.push_back(shape.name());
        }
      }
      for (size_t first = 0; first < shapes.size();
           first += kShapesPerEngineCall) {
        NFDT_RETURN_IF_ERROR(CancelledOrExpired(context));
        const size_t last =
            std::min(shapes.size(), first + kShapesPerEngineCall);
        NFDT_ASSIGN_OR_RETURN(
            std::vector<Positions> displacements,
            engine_->Transfer(target,
                              std::vector<Positions>(shapes.begin() + first,
                                                     shapes.begin() + last)));
        if (displacements.size() != last - first) {
          return absl::InternalError(
              absl::StrCat("engine returned ", displacements.size(),
                           " shapes for ", last - first));
        }
        for (size_t i = first; i < last; ++i) {
          const Positions& d = displacements[i - first];
          NFDT_RETURN_IF_ERROR(CheckDisplacements(
              d, absl::StrCat("shape ", i, " '", Echo(names[i]), "'")));
          v1::TransferBlendshapesResponse& r = out.emplace_back();
          r.set_name(names[i]);
          r.set_shape_index(static_cast<int>(i));
          r.set_shape_count(static_cast<int>(shapes.size()));
          EncodeDisplacements(d, request->displacement_encoding(),
                              r.mutable_displacements());
        }
      }
      return absl::OkStatus();
    });
    if (s.ok()) {
      writer->Deliver(std::move(out));
    } else {
      writer->Deliver(s);
    }
  };
  if (!heavy_->TrySubmit(task)) writer->Deliver(ExecutorFull(*heavy_));
  return writer;
}

}  // namespace nfdt::service
