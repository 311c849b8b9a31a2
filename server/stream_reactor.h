// One Retarget stream (internal to nfdt_service). The stream reads one
// message at a time; a start or frame is handed to an executor and the next
// read waits for it, so gRPC's callback threads never decode or register.
//
//   read -> start: resolve/register (executor) -> StreamStarted written
//   read -> frame: decode (executor) -> batcher -> answer queued -> written
//
// Its window (ServerOptions::max_in_flight) counts frames read but not yet
// written to the client; reading pauses while it is full, so a client that
// does not read holds at most that many answers. All state is under mu_;
// tasks and the idle monitor reach a reactor through its StreamLink.
#ifndef NFDT_SERVER_STREAM_REACTOR_H_
#define NFDT_SERVER_STREAM_REACTOR_H_

#include <atomic>
#include <deque>
#include <memory>
#include <mutex>
#include <string>

#include "server/server_impl.h"

namespace nfdt::service {

// Lets work that outlives a stream find it, or find it gone.
struct StreamLink {
  std::mutex mu;
  RetargetReactor* reactor = nullptr;  // null once OnDone ran
};

class RetargetReactor final
    : public grpc::ServerBidiReactor<v1::RetargetRequest,
                                     v1::RetargetResponse> {
 public:
  RetargetReactor(RetargetServer::Impl* impl,
                  grpc::CallbackServerContext* context);

  void OnReadDone(bool ok) override;
  void OnWriteDone(bool ok) override;
  void OnCancel() override;
  void OnDone() override;

  // From tasks, through the link.
  struct Started {
    std::string target_id;
    int target_vertices = 0;
  };
  void OnStarted(absl::StatusOr<Started> started);
  void OnDecoded(const absl::Status& status);
  void OnResult(int64_t index, absl::StatusOr<Positions> displacements);

  // From the idle monitor: ends a stream that has waited on its client for
  // the idle limit (DEADLINE_EXCEEDED), and cancels a finished one whose
  // client never took its status.
  void CheckIdle(Clock::time_point now);
  // From Shutdown at its deadline: UNAVAILABLE, resume after the last frame
  // written.
  void EndForDrain();

 private:
  enum class Phase { kAwaitStart, kStarting, kStreaming };

  absl::Status Admit();
  absl::Status HandleRequest();
  absl::Status HandleHalfClose();
  absl::Status HandleStart(v1::StreamStart* start);
  absl::Status HandleFrame(v1::Frame* frame);
  absl::Status HandleEnd();
  void MaybeRead();
  void Enqueue(v1::RetargetResponse response);
  void StartNextWrite();
  void Fail(const absl::Status& status);
  void MaybeFinish();
  void FinishWith(const absl::Status& status);

  RetargetServer::Impl* const impl_;
  grpc::CallbackServerContext* const context_;
  const std::shared_ptr<StreamLink> link_;
  const std::shared_ptr<std::atomic<bool>> cancelled_;  // drops queued work
  const long long number_;
  const Clock::time_point started_at_;

  std::mutex mu_;
  bool counted_ = false;  // holds one of --max-streams
  Phase phase_ = Phase::kAwaitStart;
  v1::RetargetRequest request_;
  v1::RetargetResponse current_write_;
  std::deque<v1::RetargetResponse> writes_;
  std::deque<Clock::time_point> read_at_;  // of frames not yet answered
  bool reading_ = false, writing_ = false, decoding_ = false;
  bool end_received_ = false, half_closed_ = false;
  bool summary_queued_ = false, finish_called_ = false, cancel_sent_ = false;
  absl::Status error_, outcome_;
  int window_ = 0;      // frames read, not yet written
  int unanswered_ = 0;  // frames read, no result yet (decoding or batched)
  int64_t last_index_ = -1, last_written_ = -1;
  long long frames_done_ = 0;
  Clock::time_point last_progress_, finished_at_;
  std::string target_id_, label_;
  v1::DisplacementEncoding displacement_encoding_ =
      v1::DISPLACEMENT_ENCODING_FLOAT32;
  v1::FrameEncoding frame_encoding_ = v1::FRAME_ENCODING_ABSOLUTE;
};

}  // namespace nfdt::service

#endif  // NFDT_SERVER_STREAM_REACTOR_H_
