// Integration tests of nfdt-server and nfdt-client: the real processes on
// 127.0.0.1, a real (small) model file, the real client library and CLI.
#include "server/service.h"

#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <future>
#include <limits>
#include <thread>
#include <tuple>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/client.h"
#include "core/base/files.h"
#include "core/io/draco_codec.h"
#include "core/io/mesh_io.h"
#include "core/nn/engine.h"
#include "draco/compression/encode.h"
#include "draco/point_cloud/point_cloud.h"
#include "gmock/gmock.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "nfdt/v1/nfdt.grpc.pb.h"
#include "tests/service/load.h"
#include "tests/service/process.h"
#include "tests/service/test_world.h"
#include "tests/testing/sanitizers.h"
#include "tests/testing/status_matchers.h"

namespace nfdt::testing {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

constexpr int kFrames = 60;

class ServiceTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(
        absl::StrCat(::testing::TempDir(), "/nfdt_service_", getpid()));
    fs::remove_all(*dir_);
    fs::create_directories(*dir_ + "/frames");
    world_ = new TestWorld(MakeTestWorld(16, 13, kFrames));
    ASSERT_OK(WriteTestModel(*world_, Model()));
    ASSERT_OK(WriteMesh(Target(), world_->target_neutral));
    for (int f = 0; f < kFrames; ++f) {
      Mesh frame = world_->template_rig.neutral;
      frame.positions = world_->frames[f];
      ASSERT_OK(
          WriteMesh(absl::StrFormat("%s/frames/f_%04d.obj", *dir_, f), frame));
    }
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete world_;
    delete dir_;
  }

  static std::string Model() { return *dir_ + "/model.nfdt"; }
  static std::string Target() { return *dir_ + "/target.obj"; }
  static std::string Frames() { return *dir_ + "/frames"; }
  static std::string Dir(const std::string& name) {
    const std::string d = *dir_ + "/" + name;
    fs::create_directories(d);
    return d;
  }

  // Runs nfdt-client; returns its exit code.
  static int Client(std::vector<std::string> args, std::string* out = nullptr,
                    std::string* err = nullptr,
                    const std::map<std::string, std::string>& env = {}) {
    args.insert(args.begin(), ClientBinary());
    std::string o, e;
    const int rc = RunProcess(args, &o, &e, env);
    if (out) *out = o;
    if (err) *err = e;
    if (rc != 0) std::cerr << "nfdt-client rc " << rc << ": " << e << "\n";
    return rc;
  }

  static absl::StatusOr<std::unique_ptr<client::Client>> Library(
      const std::string& address) {
    client::ClientOptions o;
    o.servers = {address};
    o.max_attempts = 3;
    o.initial_backoff_s = 0.05;
    return client::Client::Create(o);
  }

  // Output frame i of a retarget run into `out`.
  static absl::StatusOr<Mesh> OutputFrame(const std::string& out, int i) {
    return ReadMesh(absl::StrFormat("%s/frame_%06d.obj", out, i));
  }

  static std::string* dir_;
  static TestWorld* world_;
};

std::string* ServiceTest::dir_ = nullptr;
TestWorld* ServiceTest::world_ = nullptr;

// Max |a - b| over all coordinates.
double MaxDiff(const Positions& a, const Positions& b) {
  if (a.rows() != b.rows()) return std::numeric_limits<double>::infinity();
  return (a - b).cwiseAbs().maxCoeff();
}

// The real engine behind a gate the test holds (the warm-up's transfer
// waits on it) and with failures the test switches on: an engine error on
// every frame, or a stored neutral that is not the one registered (what a
// 64-bit target-id collision looks like from the server). The codes no
// input can provoke otherwise: UNAVAILABLE while warming up, and INTERNAL.
class FaultyEngine : public Engine {
 public:
  struct Switches {
    std::promise<void> open;
    std::shared_future<void> opened = open.get_future().share();
    std::atomic<bool> fail_frames{false};
    std::atomic<bool> other_neutral{false};
  };
  FaultyEngine(std::unique_ptr<Engine> engine, std::shared_ptr<Switches> s)
      : engine_(std::move(engine)), switches_(std::move(s)) {}
  const ModelInfo& info() const override { return engine_->info(); }
  const Rig& template_rig() const override { return engine_->template_rig(); }
  absl::StatusOr<std::string> RegisterTarget(
      const Mesh& neutral, const TargetOptions& options) override {
    return engine_->RegisterTarget(neutral, options);
  }
  absl::StatusOr<std::string> TargetReport(
      const std::string& target_id) const override {
    return engine_->TargetReport(target_id);
  }
  bool HasTarget(const std::string& target_id) const override {
    return engine_->HasTarget(target_id);
  }
  absl::StatusOr<Mesh> TargetNeutral(
      const std::string& target_id) const override {
    absl::StatusOr<Mesh> neutral = engine_->TargetNeutral(target_id);
    if (neutral.ok() && switches_->other_neutral) {
      neutral->positions(0, 0) += 1.0;
    }
    return neutral;
  }
  std::vector<absl::StatusOr<Positions>> TransferBatch(
      const std::vector<TargetFrame>& frames) override {
    switches_->opened.wait();
    if (switches_->fail_frames) {
      return std::vector<absl::StatusOr<Positions>>(
          frames.size(), absl::InternalError("injected device failure"));
    }
    return engine_->TransferBatch(frames);
  }

 private:
  std::unique_ptr<Engine> engine_;
  std::shared_ptr<FaultyEngine::Switches> switches_;
};

TEST_F(ServiceTest, WarmingUpAndEngineFailuresHaveTheirCodes) {
  EngineOptions engine_options;
  engine_options.threads = 1;
  ASSERT_OK_AND_ASSIGN(auto real, Engine::Load(Model(), engine_options));
  auto switches = std::make_shared<FaultyEngine::Switches>();
  service::ServerOptions options;
  options.listen = "127.0.0.1:0";
  ASSERT_OK_AND_ASSIGN(
      auto server,
      service::RetargetServer::Start(
          std::make_unique<FaultyEngine>(std::move(real), switches), options));
  auto channel = grpc::CreateChannel(absl::StrCat("127.0.0.1:", server->port()),
                                     grpc::InsecureChannelCredentials());
  auto stub = v1::Retargeting::NewStub(channel);
  const auto get_info = [&] {
    grpc::ClientContext context;
    v1::GetInfoRequest request;
    v1::GetInfoResponse response;
    return stub->GetInfo(&context, request, &response);
  };
  // The warm-up's frame waits at the gate: calls are told to come back.
  grpc::Status status = get_info();
  EXPECT_EQ(status.error_code(), grpc::UNAVAILABLE);
  EXPECT_THAT(status.error_message(), HasSubstr("warming up"));
  EXPECT_FALSE(server->serving());
  switches->open.set_value();
  ASSERT_OK(server->WaitUntilServing());
  EXPECT_TRUE(get_info().ok());

  // An engine failure ends the stream with INTERNAL, naming the frame.
  switches->fail_frames = true;
  {
    grpc::ClientContext context;
    auto stream = stub->Retarget(&context);
    v1::RetargetRequest start;
    ASSERT_OK_AND_ASSIGN(std::string neutral,
                         EncodeMeshDraco(world_->target_neutral, {0, 5}));
    start.mutable_start()->set_neutral_draco(neutral);
    ASSERT_TRUE(stream->Write(start));
    v1::RetargetRequest frame;
    frame.mutable_frame()->set_index(0);
    ASSERT_OK_AND_ASSIGN(*frame.mutable_frame()->mutable_positions_draco(),
                         EncodePositionsDraco(world_->frames[0], {0, 5}));
    ASSERT_TRUE(stream->Write(frame));
    stream->WritesDone();
    v1::RetargetResponse response;
    while (stream->Read(&response)) {
    }
    status = stream->Finish();
    EXPECT_EQ(status.error_code(), grpc::INTERNAL) << status.error_message();
    EXPECT_THAT(status.error_message(), HasSubstr("injected device failure"));
  }
  switches->fail_frames = false;

  // A resident id whose stored neutral is another mesh: INTERNAL, never
  // another character's answers.
  switches->other_neutral = true;
  {
    grpc::ClientContext context;
    v1::RegisterTargetRequest request;
    Mesh other = world_->target_neutral;
    other.positions *= 1.01;
    ASSERT_OK_AND_ASSIGN(*request.mutable_neutral_draco(),
                         EncodeMeshDraco(other, {0, 5}));
    v1::RegisterTargetResponse response;
    status = stub->RegisterTarget(&context, request, &response);
    EXPECT_EQ(status.error_code(), grpc::INTERNAL);
    EXPECT_THAT(status.error_message(), HasSubstr("content-hash collision"));
  }
  server->Shutdown(1.0);
}

TEST_F(ServiceTest, StreamsSixtyFramesMatchingTheInProcessEngine) {
  ServerProcess server;
  ASSERT_OK(
      server.Start(Model(), *dir_, {"--release-memory-idle-seconds", "0.3"}));
  ASSERT_OK(server.WaitServing());

  std::string out;
  ASSERT_EQ(
      Client({"register", "--server", server.address(), "--target", Target()},
             &out),
      0);
  const std::string id = out.substr(0, out.find('\n'));
  EXPECT_EQ(id.size(), 16u);
  // A CPU server batches one frame per engine call unless told otherwise.
  ASSERT_EQ(Client({"info", "--server", server.address()}, &out), 0);
  EXPECT_THAT(out, HasSubstr("max batch:         1\n"));
  // Idempotent: the same mesh gives the same id.
  ASSERT_EQ(
      Client({"register", "--server", server.address(), "--target", Target()},
             &out),
      0);
  EXPECT_EQ(out.substr(0, out.find('\n')), id);

  const std::string result = Dir("sixty");
  ASSERT_EQ(Client({"retarget", "--server", server.address(), "--target",
                    Target(), "--frames", Frames(), "--out", result, "--quiet"},
                   &out),
            0);
  EXPECT_THAT(out, HasSubstr("retargeted 60 frames"));

  // The in-process engine on the target as read from its file and on the
  // frames as the server decoded them: the wire adds only the Draco
  // quantisation of the frames (bound below) and float32 rounding of the
  // results. The target goes through lossless Draco, which stores
  // triangles, with its polygons' sizes beside it (neutral_face_sizes), so
  // the server registers the OBJ's quads, not their triangles: registered
  // on the triangles, the same target moves differently (checked below).
  EngineOptions engine_options;
  engine_options.threads = 1;
  ASSERT_OK_AND_ASSIGN(auto engine, Engine::Load(Model(), engine_options));
  ASSERT_OK_AND_ASSIGN(Mesh neutral, ReadMesh(Target()));
  ASSERT_OK_AND_ASSIGN(std::string target_id, engine->RegisterTarget(neutral));
  Mesh triangulated = neutral;
  triangulated.faces = PolygonFaces{};
  const Triangles triangles = Triangulate(neutral.faces);
  for (Eigen::Index t = 0; t < triangles.rows(); ++t) {
    triangulated.faces.Add({triangles(t, 0), triangles(t, 1), triangles(t, 2)});
  }
  ASSERT_GT(triangulated.faces.num_faces(), neutral.faces.num_faces())
      << "the test target should hold quads";
  ASSERT_OK_AND_ASSIGN(std::string triangles_id,
                       engine->RegisterTarget(triangulated));
  double worst_vs_triangles = 0;
  const Positions& reference = world_->template_rig.neutral.positions;
  DracoFrameCodec codec(reference, DracoOptions{14, 5});
  double worst_vs_engine = 0, worst_vs_exact = 0, codec_bound = 0;
  for (int f = 0; f < kFrames; ++f) {
    ASSERT_OK_AND_ASSIGN(std::string bytes, codec.Encode(world_->frames[f]));
    ASSERT_OK_AND_ASSIGN(Positions decoded, codec.Decode(bytes));
    codec_bound = std::max(
        codec_bound, MaxQuantisationError(world_->frames[f] - reference, 14));
    ASSERT_OK_AND_ASSIGN(auto on_wire, engine->Transfer(target_id, {decoded}));
    ASSERT_OK_AND_ASSIGN(auto exact,
                         engine->Transfer(target_id, {world_->frames[f]}));
    ASSERT_OK_AND_ASSIGN(Mesh got, OutputFrame(result, f));
    ASSERT_EQ(got.num_vertices(), neutral.num_vertices());
    EXPECT_TRUE(got.faces == neutral.faces);
    worst_vs_engine =
        std::max(worst_vs_engine,
                 MaxDiff(got.positions, neutral.positions + on_wire[0]));
    worst_vs_exact = std::max(
        worst_vs_exact, MaxDiff(got.positions, neutral.positions + exact[0]));
    ASSERT_OK_AND_ASSIGN(auto on_triangles,
                         engine->Transfer(triangles_id, {decoded}));
    worst_vs_triangles =
        std::max(worst_vs_triangles,
                 MaxDiff(got.positions, neutral.positions + on_triangles[0]));
  }
  std::cout << "max |server - engine(decoded frames)| " << worst_vs_engine
            << " mm, max |server - engine(exact frames)| " << worst_vs_exact
            << " mm, codec bound " << codec_bound
            << " mm, max |server - engine(target's triangles)| "
            << worst_vs_triangles << " mm\n";
  EXPECT_LT(worst_vs_engine, 1e-3);     // OBJ text and float32 rounding
  EXPECT_GT(worst_vs_triangles, 2e-3);  // what the face sizes change
  // The network amplifies input error by a modest factor at most.
  EXPECT_LT(worst_vs_exact, 1e-3 + 20 * codec_bound);
  EXPECT_THAT(server.Log(), HasSubstr("frames=60"));
  // Idle after the stream, the server hands its kept heap back (once).
  for (int i = 0;
       i < 100 && server.Log().find("idle: released") == std::string::npos;
       ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  EXPECT_THAT(server.Log(), HasSubstr("idle: released"));
}

TEST_F(ServiceTest, EightConcurrentStreamsGiveTheSingleStreamResult) {
  ServerProcess server;
  ASSERT_OK(server.Start(Model(), *dir_, {"--max-batch", "8"}));
  ASSERT_OK(server.WaitServing());
  ASSERT_OK_AND_ASSIGN(auto client, Library(server.address()));

  std::mutex mu;
  std::map<int64_t, Positions> single, eight;
  auto run = [&](int streams, std::map<int64_t, Positions>* out) {
    client::RetargetJob job;
    job.target_neutral = world_->target_neutral;
    for (int f = 0; f < kFrames; ++f) job.indices.push_back(f);
    job.frame = [&](int64_t i) -> absl::StatusOr<Positions> {
      return world_->frames[i];
    };
    job.sink = [&, out](int64_t i, const Positions& d) {
      std::lock_guard<std::mutex> lock(mu);
      EXPECT_EQ(out->count(i), 0u) << "frame " << i << " delivered twice";
      (*out)[i] = d;
      return absl::OkStatus();
    };
    job.streams = streams;
    return client->Retarget(job);
  };
  ASSERT_OK_AND_ASSIGN(client::RetargetSummary s1, run(1, &single));
  ASSERT_OK_AND_ASSIGN(client::RetargetSummary s8, run(8, &eight));
  EXPECT_EQ(s8.frames, kFrames);
  EXPECT_EQ(s8.streams_per_server.at(server.address()), 8);
  ASSERT_EQ(eight.size(), single.size());
  for (const auto& [i, d] : single) {  // bit-identical whatever the batch
    EXPECT_EQ(MaxDiff(d, eight[i]), 0.0) << "frame " << i;
  }
}

// Raw nfdt.v1 access for malformed input the client library never sends.
class RawStream {
 public:
  RawStream(const std::string& address)
      : stub_(v1::Retargeting::NewStub(
            grpc::CreateChannel(address, grpc::InsecureChannelCredentials()))),
        stream_(stub_->Retarget(&context_)) {}

  bool Start(const std::string& neutral_draco) {
    v1::RetargetRequest r;
    r.mutable_start()->set_neutral_draco(neutral_draco);
    return stream_->Write(r);
  }
  bool StartWithId(const std::string& id) {
    v1::RetargetRequest r;
    r.mutable_start()->set_target_id(id);
    return stream_->Write(r);
  }
  bool Frame(int64_t index, const std::string& bytes) {
    v1::RetargetRequest r;
    r.mutable_frame()->set_index(index);
    r.mutable_frame()->set_positions_draco(bytes);
    return stream_->Write(r);
  }
  bool End() {
    v1::RetargetRequest r;
    r.mutable_end();
    return stream_->Write(r);
  }
  // Reads until the end; returns the final status and frames answered (and
  // their results, when `frames` is given).
  grpc::Status Finish(int* answered = nullptr,
                      std::vector<v1::FrameResult>* frames = nullptr) {
    stream_->WritesDone();
    v1::RetargetResponse response;
    int n = 0;
    while (stream_->Read(&response)) {
      n += response.has_frame();
      if (frames != nullptr && response.has_frame()) {
        frames->push_back(response.frame());
      }
    }
    if (answered) *answered = n;
    return stream_->Finish();
  }
  grpc::ClientContext& context() { return context_; }
  grpc::ClientReaderWriter<v1::RetargetRequest, v1::RetargetResponse>&
  stream() {
    return *stream_;
  }

 private:
  grpc::ClientContext context_;
  std::unique_ptr<v1::Retargeting::Stub> stub_;
  std::unique_ptr<
      grpc::ClientReaderWriter<v1::RetargetRequest, v1::RetargetResponse>>
      stream_;
};

// A lossless Draco point cloud holding a NaN (our encoder refuses to make one).
std::string DracoWithNaN(const Positions& p) {
  draco::PointCloud pc;
  pc.set_num_points(p.rows());
  draco::GeometryAttribute ga;
  ga.Init(draco::GeometryAttribute::POSITION, nullptr, 3, draco::DT_FLOAT32,
          false, sizeof(float) * 3, 0);
  const int id = pc.AddAttribute(ga, true, p.rows());
  for (int i = 0; i < p.rows(); ++i) {
    float xyz[3] = {float(p(i, 0)), float(p(i, 1)), float(p(i, 2))};
    if (i == 5) xyz[1] = std::numeric_limits<float>::quiet_NaN();
    pc.attribute(id)->SetAttributeValue(draco::AttributeValueIndex(i), xyz);
  }
  draco::Encoder encoder;
  encoder.SetEncodingMethod(draco::POINT_CLOUD_SEQUENTIAL_ENCODING);
  draco::EncoderBuffer buffer;
  if (!encoder.EncodePointCloudToBuffer(pc, &buffer).ok()) return "";
  return std::string(buffer.data(), buffer.size());
}

TEST_F(ServiceTest, EveryBadInputGetsItsStatusWhileAnotherStreamStreams) {
  ServerProcess server;
  // Short, so the idle cases end quickly; under TSan a start message sent
  // at once took over 1 s to reach the reactor beside the good stream.
  const char* idle_seconds = kSanitized ? "4" : "1";
  ASSERT_OK(server.Start(Model(), *dir_,
                         {"--stream-idle-seconds", idle_seconds,
                          "--max-message-mb", "0.25", "--max-in-flight", "2"}));
  ASSERT_OK(server.WaitServing());

  // A good stream keeps going for the whole test, frame by frame.
  std::atomic<bool> bad_done{false};
  absl::Status good_status;
  // Read below while the stream runs (TSan found it a plain int64_t).
  std::atomic<int64_t> good_frames{0};
  std::thread good([&] {
    auto client = Library(server.address());
    if (!client.ok()) {
      good_status = client.status();
      return;
    }
    client::RetargetJob job;
    job.target_neutral = world_->target_neutral;
    for (int f = 0; f < 100000; ++f) job.indices.push_back(f);
    job.frame = [&](int64_t i) -> absl::StatusOr<Positions> {
      return world_->frames[i % kFrames];
    };
    job.sink = [&](int64_t i, const Positions& d) -> absl::Status {
      ++good_frames;
      if (bad_done.load() && good_frames > 20) {
        return absl::AbortedError("enough");  // ends the good stream
      }
      return absl::OkStatus();
    };
    absl::StatusOr<client::RetargetSummary> s = (*client)->Retarget(job);
    good_status = s.status();
  });

  ASSERT_OK_AND_ASSIGN(std::string neutral,
                       EncodeMeshDraco(world_->target_neutral, {0, 5}));
  const Positions& t = world_->template_rig.neutral.positions;
  ASSERT_OK_AND_ASSIGN(std::string good_frame, EncodePositionsDraco(t));
  ASSERT_OK_AND_ASSIGN(std::string short_frame,
                       EncodePositionsDraco(Positions(t.topRows(10))));
  struct Case {
    std::string name;
    grpc::StatusCode code;
    std::string message;
    std::function<void(RawStream&)> send;
  };
  std::vector<Case> cases = {
      {"corrupt Draco", grpc::INVALID_ARGUMENT, "frame 3: corrupt Draco",
       [&](RawStream& s) {
         s.Start(neutral);
         s.Frame(2, good_frame);
         s.Frame(3, "not a draco buffer at all");
       }},
      {"wrong vertex count", grpc::INVALID_ARGUMENT, "frame 4: .*10 vertices",
       [&](RawStream& s) {
         s.Start(neutral);
         s.Frame(4, short_frame);
       }},
      {"NaN", grpc::INVALID_ARGUMENT, "frame 7: .*(non-finite|not finite)",
       [&](RawStream& s) {
         s.Start(neutral);
         s.Frame(7, DracoWithNaN(t));
       }},
      {"unknown target", grpc::NOT_FOUND, "0123456789abcdef",
       [&](RawStream& s) { s.StartWithId("0123456789abcdef"); }},
      {"oversize", grpc::RESOURCE_EXHAUSTED, "frame 1:",
       [&](RawStream& s) {
         s.Start(neutral);
         s.Frame(1, std::string(300 * 1024, 'x'));
       }},
      {"out of order", grpc::FAILED_PRECONDITION, "frame 5 out of order",
       [&](RawStream& s) {
         s.Start(neutral);
         s.Frame(8, good_frame);
         s.Frame(5, good_frame);
       }},
      {"frame before start", grpc::FAILED_PRECONDITION,
       "before the start message",
       [&](RawStream& s) { s.Frame(0, good_frame); }},
      {"second start", grpc::FAILED_PRECONDITION, "a second start message",
       [&](RawStream& s) {
         s.Start(neutral);
         s.Frame(1, good_frame);
         s.Start(neutral);
       }},
      {"frame after end", grpc::FAILED_PRECONDITION,
       "frame 2 after the end message",
       [&](RawStream& s) {
         s.Start(neutral);
         s.Frame(1, good_frame);
         s.End();
         s.Frame(2, good_frame);
       }},
      {"start after end", grpc::FAILED_PRECONDITION,
       "start message after the end message",
       [&](RawStream& s) {
         s.Start(neutral);
         s.End();
         s.Start(neutral);
       }},
      {"end before start", grpc::FAILED_PRECONDITION,
       "end message before the start message", [&](RawStream& s) { s.End(); }},
      {"huge unknown id", grpc::NOT_FOUND, "bytes\\) is not registered",
       [&](RawStream& s) { s.StartWithId(std::string(100000, 'a')); }},
  };
  for (const Case& c : cases) {
    RawStream stream(server.address());
    c.send(stream);
    grpc::Status status = stream.Finish();
    EXPECT_EQ(status.error_code(), c.code)
        << c.name << ": " << status.error_message();
    EXPECT_THAT(status.error_message(), ::testing::ContainsRegex(c.message))
        << c.name;
    // Echoed names are cut short: the status fits gRPC's metadata limit.
    EXPECT_LT(status.error_message().size(), 1024u) << c.name;
  }
  {  // RegisterTarget checks the size before decoding anything.
    auto stub = v1::Retargeting::NewStub(grpc::CreateChannel(
        server.address(), grpc::InsecureChannelCredentials()));
    for (const std::string& bytes :
         {std::string(300 * 1024, 'x'), neutral + std::string(300 * 1024, 0)}) {
      grpc::ClientContext context;
      v1::RegisterTargetRequest request;
      request.set_neutral_draco(bytes);
      v1::RegisterTargetResponse response;
      grpc::Status status = stub->RegisterTarget(&context, request, &response);
      EXPECT_EQ(status.error_code(), grpc::RESOURCE_EXHAUSTED)
          << status.error_message();
      EXPECT_THAT(status.error_message(), HasSubstr("over the limit"));
    }
  }
  {  // No first message: the idle limit ends it.
    grpc::ClientContext context;
    auto stub = v1::Retargeting::NewStub(grpc::CreateChannel(
        server.address(), grpc::InsecureChannelCredentials()));
    auto stream = stub->Retarget(&context);
    v1::RetargetResponse response;
    while (stream->Read(&response)) {
    }
    grpc::Status status = stream->Finish();
    EXPECT_EQ(status.error_code(), grpc::DEADLINE_EXCEEDED)
        << status.error_message();
    EXPECT_THAT(status.error_message(), HasSubstr("no start message"));
  }
  const int64_t frames_during_bad = good_frames;
  bad_done = true;
  good.join();
  EXPECT_GT(frames_during_bad, 0);
  // The good stream ended only because its sink said so.
  EXPECT_THAT(good_status, StatusIs(absl::StatusCode::kAborted));
  ASSERT_OK(server.WaitServing());
}

// Polls until `dir` holds at least `n` files.
void WaitForFiles(const std::string& dir, int n) {
  const auto deadline =
      std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (std::chrono::steady_clock::now() < deadline) {
    int count = 0;
    for (const auto& e : fs::directory_iterator(dir)) {
      count += e.path().extension() == ".obj";
    }
    if (count >= n) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ADD_FAILURE() << "timed out waiting for " << n << " files in " << dir;
}

// Waits (up to 60 s) until `server` has logged the start of a stream.
void WaitForStreamStart(const ServerProcess& server) {
  const auto deadline =
      std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (std::chrono::steady_clock::now() < deadline) {
    if (server.Log().find(" started peer=") != std::string::npos) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ADD_FAILURE() << "timed out waiting for a stream start in the log: "
                << server.Log();
}

TEST_F(ServiceTest, ClientKilledMidStreamLeavesTheServerHealthy) {
  ServerProcess server;
  ASSERT_OK(server.Start(Model(), *dir_, {"--max-batch", "1"}));
  ASSERT_OK(server.WaitServing());
  const std::string out = Dir("killed");
  ASSERT_OK_AND_ASSIGN(
      Process client,
      Process::Start(
          {ClientBinary(), "retarget", "--server", server.address(), "--target",
           Target(), "--frames", Frames(), "--out", out, "--quiet"},
          out + "/stdout", out + "/stderr"));
  WaitForFiles(out, 3);
  client.Signal(SIGKILL);
  EXPECT_EQ(client.Wait(), 128 + SIGKILL);
  ASSERT_OK(server.WaitServing());
  // Still serving streams; and --resume completes the killed job.
  ASSERT_EQ(
      Client({"retarget", "--server", server.address(), "--target", Target(),
              "--frames", Frames(), "--out", out, "--resume", "--quiet"}),
      0);
  for (int f = 0; f < kFrames; ++f) EXPECT_OK(OutputFrame(out, f).status());
}

std::string FileText(const std::string& path) {
  return ReadFileToString(path).value_or("<missing " + path + ">");
}

TEST_F(ServiceTest, ResumeAfterServerRestartGivesIdenticalFrames) {
  // Batches of up to 8 frames form differently in the two runs; a frame's
  // result does not depend on its batch.
  const std::vector<std::string> flags = {"--max-batch", "8"};
  const std::string reference = Dir("uninterrupted");
  const std::string resumed = Dir("resumed");
  int port = 0;
  {
    ServerProcess server;
    ASSERT_OK(server.Start(Model(), *dir_, flags));
    ASSERT_OK(server.WaitServing());
    port = server.port();
    ASSERT_EQ(
        Client({"retarget", "--server", server.address(), "--target", Target(),
                "--frames", Frames(), "--out", reference, "--quiet"}),
        0);
  }
  auto server = std::make_unique<ServerProcess>();
  ASSERT_OK(server->Start(Model(), *dir_, flags, port));
  ASSERT_OK(server->WaitServing());
  const std::string address = server->address();
  ASSERT_OK_AND_ASSIGN(
      Process client,
      Process::Start({ClientBinary(), "retarget", "--server", address,
                      "--target", Target(), "--frames", Frames(), "--out",
                      resumed, "--quiet", "--max-attempts", "50"},
                     *dir_ + "/resumed.stdout", *dir_ + "/resumed.stderr"));
  WaitForFiles(resumed, 10);
  server->Kill(SIGKILL);
  server->Wait();
  server = std::make_unique<ServerProcess>();
  ASSERT_OK(server->Start(Model(), *dir_, flags, port));
  EXPECT_EQ(client.Wait(), 0) << FileText(*dir_ + "/resumed.stderr");
  const std::string summary = FileText(*dir_ + "/resumed.stdout");
  EXPECT_THAT(summary, HasSubstr("retargeted 60 frames"));
  EXPECT_THAT(summary, ::testing::Not(HasSubstr(" 0 retries")));
  for (int f = 0; f < kFrames; ++f) {
    const std::string name = absl::StrFormat("/frame_%06d.obj", f);
    EXPECT_TRUE(FileText(resumed + name) == FileText(reference + name))
        << "frame " << f << " differs or is missing";
  }
}

TEST_F(ServiceTest, FailsOverToAnotherServerWithIdenticalFrames) {
  const std::vector<std::string> flags = {"--max-batch", "1", "--max-in-flight",
                                          "1"};
  ServerProcess a, b;
  ASSERT_OK(a.Start(Model(), *dir_, flags));
  ASSERT_OK(b.Start(Model(), *dir_, flags));
  ASSERT_OK(a.WaitServing());
  ASSERT_OK(b.WaitServing());
  const std::string reference = Dir("failover_reference");
  const std::string out = Dir("failover");
  ASSERT_EQ(Client({"retarget", "--server", a.address(), "--target", Target(),
                    "--frames", Frames(), "--out", reference, "--quiet"}),
            0);
  ASSERT_OK_AND_ASSIGN(
      Process client,
      Process::Start({ClientBinary(), "retarget", "--server", a.address(),
                      "--server", b.address(), "--streams", "4", "--target",
                      Target(), "--frames", Frames(), "--out", out, "--quiet"},
                     *dir_ + "/failover.stdout", *dir_ + "/failover.stderr"));
  // b registers the target first (a has it from the reference run), so its
  // streams start later: kill it once it serves one, mid-job.
  WaitForFiles(out, 8);
  WaitForStreamStart(b);
  b.Kill(SIGKILL);
  EXPECT_EQ(client.Wait(), 0) << FileText(*dir_ + "/failover.stderr");
  const std::string summary = FileText(*dir_ + "/failover.stdout");
  EXPECT_THAT(summary, HasSubstr("retargeted 60 frames"));
  EXPECT_THAT(summary, HasSubstr("127.0.0.1:" + std::to_string(b.port())));
  EXPECT_THAT(summary, ::testing::Not(HasSubstr(" 0 retries")));  // failed over
  // Both servers served streams, the killed one included (its streams never
  // ended, so only their start lines are in its log).
  EXPECT_THAT(a.Log(), ::testing::ContainsRegex("stream [0-9]+ started peer="));
  EXPECT_THAT(b.Log(), ::testing::ContainsRegex("stream [0-9]+ started peer="));
  for (int f = 0; f < kFrames; ++f) {
    const std::string name = absl::StrFormat("/frame_%06d.obj", f);
    EXPECT_TRUE(FileText(out + name) == FileText(reference + name))
        << "frame " << f << " differs or is missing";
  }
}

TEST_F(ServiceTest, RefusesCallsWithoutTheRightToken) {
  const std::string token_file = *dir_ + "/token";
  ASSERT_OK(WriteFileAtomically(token_file, "s3cret-token\n"));
  ServerProcess server;
  ASSERT_OK(server.Start(Model(), *dir_, {"--token-file", token_file}));
  ASSERT_OK(server.WaitServing());  // health needs no token (probes)
  const std::string wrong = *dir_ + "/wrong";
  ASSERT_OK(WriteFileAtomically(wrong, "guess"));
  std::string err;
  EXPECT_EQ(Client({"info", "--server", server.address()}, nullptr, &err,
                   {{"NFDT_TOKEN", ""}}),
            4);
  EXPECT_THAT(err, HasSubstr("UNAUTHENTICATED"));
  EXPECT_EQ(
      Client({"info", "--server", server.address(), "--token-file", wrong},
             nullptr, &err),
      4);
  EXPECT_EQ(Client({"retarget", "--server", server.address(), "--target",
                    Target(), "--frames", Frames(), "--out", Dir("denied"),
                    "--token-file", wrong, "--quiet"}),
            4);
  EXPECT_EQ(Client({"info", "--server", server.address(), "--token-file",
                    token_file}),
            0);
  EXPECT_EQ(Client({"info", "--server", server.address()}, nullptr, nullptr,
                   {{"NFDT_TOKEN", "s3cret-token"}}),
            0);
  EXPECT_THAT(server.Log(), ::testing::Not(HasSubstr("s3cret")));
}

TEST_F(ServiceTest, ClientRefusesFramesOfAnotherTemplateUnlessMapped) {
  ServerProcess server;
  ASSERT_OK(server.Start(Model(), *dir_, {}));
  ASSERT_OK(server.WaitServing());
  // The model's own template passes; a neutral 0.5 mm off is refused with
  // the distance, exit 1, and --map-template moves the frames onto the
  // model's template: the same output as frames authored against it.
  const std::string own = Dir("template_own") + "/neutral.obj";
  ASSERT_OK(WriteMesh(own, world_->template_rig.neutral));
  Mesh moved = world_->template_rig.neutral;
  moved.positions.col(2).array() += 0.5;
  const std::string other = Dir("template_other") + "/neutral.obj";
  ASSERT_OK(WriteMesh(other, moved));
  const std::string shifted_frames = Dir("frames_other");
  for (int f = 0; f < 3; ++f) {
    Mesh frame = moved;
    frame.positions = world_->frames[f];
    frame.positions.col(2).array() += 0.5;
    ASSERT_OK(
        WriteMesh(absl::StrFormat("%s/f_%04d.obj", shifted_frames, f), frame));
  }
  const std::string a = Dir("tmpl_own_out"), b = Dir("tmpl_mapped_out");
  ASSERT_EQ(Client({"retarget", "--server", server.address(), "--target",
                    Target(), "--frames", Frames(), "--range", "0-2",
                    "--template", own, "--out", a, "--quiet"}),
            0);
  std::string err;
  EXPECT_EQ(Client({"retarget", "--server", server.address(), "--target",
                    Target(), "--frames", shifted_frames, "--template", other,
                    "--out", Dir("tmpl_refused"), "--quiet"},
                   nullptr, &err),
            1);
  EXPECT_THAT(err, HasSubstr("template neutral differs from the template "
                             "the server's model was trained for by up to "
                             "0.500 mm"));
  ASSERT_EQ(Client({"retarget", "--server", server.address(), "--target",
                    Target(), "--frames", shifted_frames, "--template", other,
                    "--map-template", "--out", b, "--quiet"}),
            0);
  for (int f = 0; f < 3; ++f) {
    ASSERT_OK_AND_ASSIGN(Mesh x, OutputFrame(a, f));
    ASSERT_OK_AND_ASSIGN(Mesh y, OutputFrame(b, f));
    EXPECT_LT(MaxDiff(x.positions, y.positions), 1e-3) << "frame " << f;
  }
}

TEST_F(ServiceTest, ServesOverTlsWithATestCertificate) {
  const std::string tls = Dir("tls");
  const std::string openssl = absl::StrCat(
      "openssl req -x509 -newkey rsa:2048 -nodes -days 1 -subj /CN=localhost "
      "-addext subjectAltName=DNS:localhost,IP:127.0.0.1 -keyout ",
      tls, "/key.pem -out ", tls, "/cert.pem 2>/dev/null");
  ASSERT_EQ(std::system(openssl.c_str()), 0) << openssl;
  ServerProcess server;
  ASSERT_OK(server.Start(
      Model(), *dir_,
      {"--tls-cert", tls + "/cert.pem", "--tls-key", tls + "/key.pem"}));
  const std::vector<std::string> tls_flags = {"--tls-ca", tls + "/cert.pem"};
  ASSERT_OK(server.WaitServing(tls_flags));
  std::string out;
  EXPECT_EQ(Client({"info", "--server", server.address(), "--tls-ca",
                    tls + "/cert.pem"},
                   &out),
            0);
  EXPECT_THAT(out, HasSubstr("template vertices: 256"));
  EXPECT_EQ(
      Client({"retarget", "--server", server.address(), "--tls-ca",
              tls + "/cert.pem", "--target", Target(), "--frames", Frames(),
              "--range", "10-19", "--out", Dir("tls_out"), "--quiet"}),
      0);
  EXPECT_OK(OutputFrame(*dir_ + "/tls_out", 19).status());
  // Plaintext against the TLS port fails (retryable: exit 3).
  EXPECT_EQ(Client({"info", "--server", server.address(), "--timeout", "2",
                    "--max-attempts", "1"}),
            3);
}

TEST_F(ServiceTest, RefusesARemoteAddressWithoutTlsAndToken) {
  std::string err;
  const int rc =
      RunProcess({ServerBinary(), "--model", Model(), "--listen", "0.0.0.0:0"},
                 nullptr, &err);
  EXPECT_EQ(rc, 2);
  EXPECT_THAT(err, HasSubstr("--allow-insecure-remote"));
}

TEST_F(ServiceTest, TransfersTheTemplateRig) {
  ServerProcess server;
  ASSERT_OK(server.Start(Model(), *dir_));
  ASSERT_OK(server.WaitServing());
  const std::string rig_dir = Dir("rig") + "/target_rig";
  ASSERT_EQ(Client({"transfer-rig", "--server", server.address(), "--target",
                    Target(), "--out", rig_dir}),
            0);
  ASSERT_OK_AND_ASSIGN(Rig rig, ReadRig(rig_dir));
  ASSERT_EQ(rig.num_shapes(), 3);
  EXPECT_GE(rig.FindShape("raise"), 0);
  EXPECT_EQ(rig.neutral.num_vertices(), world_->target_neutral.num_vertices());
  // The raise shape moves the target (it is not the neutral).
  EXPECT_GT(MaxDiff(rig.shapes[rig.FindShape("raise")].positions,
                    rig.neutral.positions),
            0.5);

  // The same target delivered in centimetres: detected, or declared; the
  // shapes come back in centimetres, the same motion.
  Mesh cm = world_->target_neutral;
  cm.positions *= 0.1;
  const std::string cm_path = Dir("rig") + "/target_cm.obj";
  ASSERT_OK(WriteMesh(cm_path, cm));
  std::string err;
  ASSERT_EQ(
      Client({"register", "--server", server.address(), "--target", cm_path},
             nullptr, &err),
      0);
  EXPECT_THAT(err, HasSubstr("units cm"));
  for (const std::string units : {"auto", "cm"}) {
    const std::string cm_dir = Dir("rig") + "/target_rig_cm_" + units;
    ASSERT_EQ(Client({"transfer-rig", "--server", server.address(), "--target",
                      cm_path, "--target-units", units, "--out", cm_dir}),
              0);
    ASSERT_OK_AND_ASSIGN(Rig rig_cm, ReadRig(cm_dir));
    ASSERT_EQ(rig_cm.num_shapes(), rig.num_shapes());
    for (int k = 0; k < rig.num_shapes(); ++k) {
      EXPECT_LT(MaxDiff(Positions(10.0 * rig_cm.shapes[k].positions),
                        rig.shapes[k].positions),
                1e-3)
          << units << " " << rig.shapes[k].name;
    }
  }
  EXPECT_EQ(
      Client({"transfer-rig", "--server", server.address(), "--target", cm_path,
              "--target-units", "feet", "--out", Dir("rig") + "/never"},
             nullptr, &err),
      2);  // usage
  EXPECT_THAT(err, HasSubstr("--target-units"));

  // The same target as Blender keeps it (+z up, the face along -y): read
  // as the flags say, the shapes come back in its own axes, the same
  // motion.
  Mesh blender = world_->target_neutral;
  for (int v = 0; v < blender.num_vertices(); ++v) {
    const Eigen::RowVector3d p = world_->target_neutral.positions.row(v);
    blender.positions.row(v) << p[0], -p[2], p[1];
  }
  const std::string blender_path = Dir("rig") + "/target_blender.obj";
  ASSERT_OK(WriteMesh(blender_path, blender));
  const std::string blender_dir = Dir("rig") + "/target_rig_blender";
  ASSERT_EQ(Client({"transfer-rig", "--server", server.address(), "--target",
                    blender_path, "--target-up", "+z", "--target-front", "-y",
                    "--out", blender_dir}),
            0);
  ASSERT_OK_AND_ASSIGN(Rig rig_blender, ReadRig(blender_dir));
  ASSERT_EQ(rig_blender.num_shapes(), rig.num_shapes());
  for (int k = 0; k < rig.num_shapes(); ++k) {
    Positions back(rig_blender.shapes[k].positions.rows(), 3);
    for (int v = 0; v < back.rows(); ++v) {
      const Eigen::RowVector3d p = rig_blender.shapes[k].positions.row(v);
      back.row(v) << p[0], p[2], -p[1];
    }
    EXPECT_LT(MaxDiff(back, rig.shapes[k].positions), 1e-3)
        << rig.shapes[k].name;
  }
  // Without the flags the server reads it +y up (a face without a neck)
  // and finds no face where it looks: an error that says so.
  EXPECT_EQ(Client({"transfer-rig", "--server", server.address(), "--target",
                    blender_path, "--out", Dir("rig") + "/never"},
                   nullptr, &err),
            1);
  EXPECT_THAT(err, HasSubstr("facing +z with +y up"));
  EXPECT_EQ(Client({"transfer-rig", "--server", server.address(), "--target",
                    blender_path, "--target-up", "+z", "--target-front", "-z",
                    "--out", Dir("rig") + "/never"},
                   nullptr, &err),
            1);
  EXPECT_THAT(err, HasSubstr("must not lie along the up axis"));

  // An unknown LengthUnit on the wire is the caller's error, named.
  auto stub = v1::Retargeting::NewStub(grpc::CreateChannel(
      server.address(), grpc::InsecureChannelCredentials()));
  grpc::ClientContext context;
  v1::RegisterTargetRequest request;
  ASSERT_OK_AND_ASSIGN(std::string draco, EncodeMeshDraco(cm, {0, 5}));
  request.set_neutral_draco(draco);
  request.set_target_units(static_cast<v1::LengthUnit>(99));
  v1::RegisterTargetResponse response;
  grpc::Status status = stub->RegisterTarget(&context, request, &response);
  EXPECT_EQ(status.error_code(), grpc::INVALID_ARGUMENT);
  EXPECT_THAT(status.error_message(), HasSubstr("target_units"));
  // So is an unknown Axis, and a front along the up axis.
  for (const auto& [up, front, field] :
       {std::tuple{99, 0, "target_up"}, std::tuple{0, -1, "target_front"},
        std::tuple{5, 6, "must not lie along target_up"}}) {
    grpc::ClientContext axis_context;
    request.set_target_units(v1::LENGTH_UNIT_AUTO);
    request.set_target_up(static_cast<v1::Axis>(up));
    request.set_target_front(static_cast<v1::Axis>(front));
    status = stub->RegisterTarget(&axis_context, request, &response);
    EXPECT_EQ(status.error_code(), grpc::INVALID_ARGUMENT) << field;
    EXPECT_THAT(status.error_message(), HasSubstr(field));
  }
  // Polygon sizes that do not group the Draco triangles are named; so are
  // sizes beside a target id (they belong to an inline neutral).
  request.set_target_up(v1::AXIS_AUTO);
  request.set_target_front(v1::AXIS_AUTO);
  ASSERT_OK_AND_ASSIGN(Mesh target, ReadMesh(Target()));
  const int triangles = static_cast<int>(Triangulate(target.faces).rows());
  ASSERT_OK_AND_ASSIGN(draco, EncodeMeshDraco(target, {0, 5}));
  request.set_neutral_draco(draco);
  for (const auto& [sizes, message] :
       {std::pair{std::vector<uint32_t>(triangles + 1, 3), "make"},
        std::pair{std::vector<uint32_t>{2}, "at least 3"}}) {
    grpc::ClientContext sizes_context;
    request.mutable_neutral_face_sizes()->Assign(sizes.begin(), sizes.end());
    status = stub->RegisterTarget(&sizes_context, request, &response);
    EXPECT_EQ(status.error_code(), grpc::INVALID_ARGUMENT) << message;
    EXPECT_THAT(status.error_message(), HasSubstr("neutral_face_sizes: "))
        << status.error_message();
    EXPECT_THAT(status.error_message(), HasSubstr(message));
  }
  grpc::ClientContext by_id_context;
  v1::TransferBlendshapesRequest by_id;
  by_id.set_target_id("0123456789abcdef");
  by_id.add_neutral_face_sizes(4);
  auto reader = stub->TransferBlendshapes(&by_id_context, by_id);
  v1::TransferBlendshapesResponse shape;
  while (reader->Read(&shape)) {
  }
  status = reader->Finish();
  EXPECT_EQ(status.error_code(), grpc::INVALID_ARGUMENT);
  EXPECT_THAT(status.error_message(), HasSubstr("neutral_face_sizes"));
}

// A lossless frame of `t` whose Draco header claims 2^31-1 points (the
// point count follows the 11-byte header of a sequential point cloud); ""
// when the encoder's layout is not the one expected.
std::string HugePointCountFrame(const Positions& t) {
  absl::StatusOr<std::string> bytes = EncodePositionsDraco(t, {0, 5});
  if (!bytes.ok() || bytes->size() < 15) return "";
  int32_t count = 0;
  std::memcpy(&count, bytes->data() + 11, 4);
  if (count != t.rows()) return "";
  const int32_t huge = std::numeric_limits<int32_t>::max();
  std::memcpy(&(*bytes)[11], &huge, 4);
  return *bytes;
}

// Whether core/io's DecodePositionsDraco refuses `bytes` with an error
// status (whatever its code: the server calls any frame it cannot decode
// INVALID_ARGUMENT) instead of allocating for its header's count: decoded in
// a child process allowed 1 GiB more address space than it has.
bool CoreIoRefusesUpFront(const std::string& bytes, int vertices) {
  std::ifstream in("/proc/self/status");  // procfs: no size, read a stream
  std::string line;
  long long size = -1;
  while (std::getline(in, line)) {
    if (line.rfind("VmSize:", 0) == 0)
      size = std::atoll(line.c_str() + 7) * 1024;
  }
  if (size < 0) return false;
  const pid_t pid = fork();
  if (pid == 0) {
    const rlimit limit = {static_cast<rlim_t>(size + (1LL << 30)),
                          static_cast<rlim_t>(size + (1LL << 30))};
    setrlimit(RLIMIT_AS, &limit);
    alarm(20);
    try {
      absl::StatusOr<Positions> p = DecodePositionsDraco(bytes, vertices);
      _exit(p.ok() ? 1 : 0);
    } catch (...) {
      _exit(2);
    }
  }
  int wstatus = 0;
  waitpid(pid, &wstatus, 0);
  return WIFEXITED(wstatus) && WEXITSTATUS(wstatus) == 0;
}

// Polls (up to `seconds`) until the server process has exited.
bool WaitForExit(ServerProcess& server, double seconds) {
  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::milliseconds(int(seconds * 1000));
  while (std::chrono::steady_clock::now() < deadline) {
    if (server.Exited()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return server.Exited();
}

double SecondsSince(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t)
      .count();
}

TEST_F(ServiceTest, HugeDracoPointCountEndsTheCallAndFreesItsSlot) {
  const Positions& t = world_->template_rig.neutral.positions;
  const std::string huge = HugePointCountFrame(t);
  ASSERT_FALSE(huge.empty()) << "Draco's sequential header changed";
  // Where core/io bounds the count before allocating, the frame is simply
  // invalid; where it does not yet, the server (capped at 4 GiB of address
  // space here, like the probe) runs out of memory decoding it and must
  // still answer.
  const bool bounded = CoreIoRefusesUpFront(huge, static_cast<int>(t.rows()));
  const grpc::StatusCode expected =
      bounded ? grpc::INVALID_ARGUMENT : grpc::RESOURCE_EXHAUSTED;
  std::cout << (bounded ? "core/io refuses the header: INVALID_ARGUMENT\n"
                        : "core/io allocates for the header's count: the "
                          "capped server answers RESOURCE_EXHAUSTED\n");
  ServerProcess server;
  server.set_address_space_limit(4LL << 30);
  ASSERT_OK(server.Start(Model(), *dir_,
                         {"--max-streams", "1", "--drain-seconds", "1"}));
  ASSERT_OK(server.WaitServing());
  ASSERT_OK_AND_ASSIGN(std::string neutral,
                       EncodeMeshDraco(world_->target_neutral, {0, 5}));
  ASSERT_OK_AND_ASSIGN(std::string good_frame, EncodePositionsDraco(t));
  // One stream slot: each round needs the slot the last one held.
  for (int round = 0; round < 3; ++round) {
    RawStream stream(server.address());
    stream.Start(neutral);
    stream.Frame(1, good_frame);
    stream.Frame(2, huge);
    const auto start = std::chrono::steady_clock::now();
    const grpc::Status status = stream.Finish();
    EXPECT_EQ(status.error_code(), expected) << status.error_message();
    EXPECT_THAT(status.error_message(), HasSubstr("frame 2"));
    EXPECT_LT(SecondsSince(start), 15.0);
  }
  {
    RawStream stream(server.address());
    stream.Start(neutral);
    stream.Frame(0, good_frame);
    stream.End();
    int answered = 0;
    const grpc::Status status = stream.Finish(&answered);
    EXPECT_TRUE(status.ok()) << status.error_message();
    EXPECT_EQ(answered, 1);
  }
  {  // The same bytes as a rig shape.
    auto stub = v1::Retargeting::NewStub(grpc::CreateChannel(
        server.address(), grpc::InsecureChannelCredentials()));
    grpc::ClientContext context;
    v1::TransferBlendshapesRequest request;
    request.set_neutral_draco(neutral);
    v1::TemplateShape* shape = request.add_shapes();
    shape->set_name("huge");
    shape->set_positions_draco(huge);
    auto reader = stub->TransferBlendshapes(&context, request);
    v1::TransferBlendshapesResponse response;
    while (reader->Read(&response)) {
    }
    const grpc::Status status = reader->Finish();
    EXPECT_EQ(status.error_code(), expected) << status.error_message();
    EXPECT_THAT(status.error_message(), HasSubstr("shapes[0]"));
  }
  server.Kill(SIGTERM);
  EXPECT_TRUE(WaitForExit(server, 1 + 5 + 2)) << server.Log();
  EXPECT_EQ(server.Wait(), 0);
}

// The float32 values of an answer.
std::vector<float> Floats(const v1::Displacements& d) {
  std::vector<float> out(d.data().size() / 4);
  std::memcpy(out.data(), d.data().data(), out.size() * 4);
  return out;
}

TEST_F(ServiceTest, RefusesCoordinatesOutOfRangeAndNeverAnswersNonFinite) {
  ServerProcess server;
  ASSERT_OK(server.Start(Model(), *dir_));
  ASSERT_OK(server.WaitServing());
  ASSERT_OK_AND_ASSIGN(std::string neutral,
                       EncodeMeshDraco(world_->target_neutral, {0, 5}));
  const Positions& t = world_->template_rig.neutral.positions;
  ASSERT_OK_AND_ASSIGN(std::string good_frame, EncodePositionsDraco(t));
  for (const double value : {1e30, -2e5}) {
    Positions far = t;
    far(7, 1) = value;
    ASSERT_OK_AND_ASSIGN(std::string bytes, EncodePositionsDraco(far, {0, 5}));
    RawStream stream(server.address());
    stream.Start(neutral);
    stream.Frame(1, good_frame);
    stream.Frame(2, bytes);
    const grpc::Status status = stream.Finish();
    EXPECT_EQ(status.error_code(), grpc::INVALID_ARGUMENT) << value;
    EXPECT_THAT(status.error_message(),
                HasSubstr("frame 2: vertex 7 coordinate y"));
  }
  {  // A target neutral out of range.
    Mesh far = world_->target_neutral;
    far.positions(3, 0) = 1e30;
    ASSERT_OK_AND_ASSIGN(std::string bytes, EncodeMeshDraco(far, {0, 5}));
    auto stub = v1::Retargeting::NewStub(grpc::CreateChannel(
        server.address(), grpc::InsecureChannelCredentials()));
    grpc::ClientContext context;
    v1::RegisterTargetRequest request;
    request.set_neutral_draco(bytes);
    v1::RegisterTargetResponse response;
    const grpc::Status status =
        stub->RegisterTarget(&context, request, &response);
    EXPECT_EQ(status.error_code(), grpc::INVALID_ARGUMENT);
    EXPECT_THAT(status.error_message(),
                HasSubstr("neutral_draco: vertex 3 coordinate x"));
  }
  // Inside the range but far from any face: an answer, if there is one, is
  // finite and within the displacement bound; otherwise an error naming
  // the frame, never OK with garbage.
  for (const double value : {9e4, -5e4, 3e3}) {
    Positions far = t;
    far(7, 1) = value;
    ASSERT_OK_AND_ASSIGN(std::string bytes, EncodePositionsDraco(far, {0, 5}));
    RawStream stream(server.address());
    stream.Start(neutral);
    stream.Frame(3, bytes);
    stream.End();
    std::vector<v1::FrameResult> frames;
    const grpc::Status status = stream.Finish(nullptr, &frames);
    if (status.ok()) {
      ASSERT_EQ(frames.size(), 1u);
      for (float f : Floats(frames[0].displacements())) {
        ASSERT_TRUE(std::isfinite(f) && std::abs(f) <= 1e5) << value;
      }
    } else {
      EXPECT_EQ(status.error_code(), grpc::INVALID_ARGUMENT);
      EXPECT_THAT(status.error_message(), HasSubstr("frame 3: vertex"));
    }
    std::cout << "coordinate " << value << ": "
              << (status.ok() ? "finite answer" : status.error_message())
              << "\n";
  }
}

TEST_F(ServiceTest, BlankTokenRefusesToStartAndExposedListenersWarn) {
  const std::string blank = *dir_ + "/blank_token";
  const std::string empty = *dir_ + "/empty_token";
  ASSERT_OK(WriteFileAtomically(blank, "  \n\t\n"));
  ASSERT_OK(WriteFileAtomically(empty, ""));
  const std::vector<std::string> base = {ServerBinary(), "--model", Model(),
                                         "--listen", "127.0.0.1:0"};
  for (const std::string& file : {blank, empty}) {
    std::vector<std::string> argv = base;
    argv.insert(argv.end(), {"--token-file", file});
    std::string err;
    EXPECT_EQ(RunProcess(argv, nullptr, &err, {{"NFDT_TOKEN", ""}}), 1);
    EXPECT_THAT(err, HasSubstr("is empty or blank"));
  }
  std::string err;
  EXPECT_EQ(RunProcess(base, nullptr, &err, {{"NFDT_TOKEN", " \t "}}), 1);
  EXPECT_THAT(err, HasSubstr("NFDT_TOKEN is empty or blank"));

  service::ServerOptions o;
  o.listen = "0.0.0.0:50051";
  o.allow_insecure_remote = true;
  EXPECT_THAT(service::SecurityWarning(o),
              HasSubstr("without TLS and without a token"));
  o.token = "t";
  EXPECT_THAT(service::SecurityWarning(o), HasSubstr("plaintext"));
  o.listen = "127.0.0.1:50051";
  EXPECT_EQ(service::SecurityWarning(o), "");
}

TEST_F(ServiceTest, GetInfoCountsTargetsAndStreamsAndHealthWaits) {
  ServerProcess server;
  ASSERT_OK(server.Start(Model(), *dir_, {"--max-streams", "1"}));
  // health --wait polls until the warm-up is done.
  std::string out;
  EXPECT_EQ(
      Client({"health", "--server", server.address(), "--wait", "60"}, &out),
      0);
  EXPECT_EQ(out, "SERVING\n");
  auto stub = v1::Retargeting::NewStub(grpc::CreateChannel(
      server.address(), grpc::InsecureChannelCredentials()));
  auto info = [&] {
    grpc::ClientContext context;
    v1::GetInfoRequest request;
    v1::GetInfoResponse response;
    EXPECT_TRUE(stub->GetInfo(&context, request, &response).ok());
    return response;
  };
  EXPECT_EQ(info().registered_targets(), 1);  // the warm-up's template
  ASSERT_OK_AND_ASSIGN(std::string neutral,
                       EncodeMeshDraco(world_->target_neutral, {0, 5}));
  for (int i = 0; i < 2; ++i) {
    grpc::ClientContext context;
    v1::RegisterTargetRequest request;
    request.set_neutral_draco(neutral);
    v1::RegisterTargetResponse response;
    ASSERT_TRUE(stub->RegisterTarget(&context, request, &response).ok());
    EXPECT_EQ(response.already_registered(), i == 1);
  }
  EXPECT_EQ(info().registered_targets(), 2);
  {  // The one stream slot taken: another stream is UNAVAILABLE.
    RawStream first(server.address());
    first.Start(neutral);
    for (int i = 0; i < 100 && info().active_streams() == 0; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    EXPECT_EQ(info().active_streams(), 1);
    RawStream second(server.address());
    second.Start(neutral);
    const grpc::Status status = second.Finish();
    EXPECT_EQ(status.error_code(), grpc::UNAVAILABLE);
    EXPECT_THAT(status.error_message(), HasSubstr("stream limit"));
    first.context().TryCancel();  // the server logs CANCELLED
    EXPECT_EQ(first.Finish().error_code(), grpc::CANCELLED);
  }
  for (int i = 0;
       i < 100 && server.Log().find("outcome=CANCELLED") == std::string::npos;
       ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_THAT(server.Log(), HasSubstr("outcome=CANCELLED"));
  EXPECT_EQ(info().active_streams(), 0);
  // Nothing listening: --wait gives up after its seconds (exit 3).
  const auto start = std::chrono::steady_clock::now();
  EXPECT_EQ(Client({"health", "--server", "127.0.0.1:1", "--wait", "1"}), 3);
  EXPECT_LT(SecondsSince(start), 20.0);
}

TEST_F(ServiceTest, DrainLetsOpenStreamsFinishAndRefusesNewOnes) {
  ServerProcess server;
  ASSERT_OK(server.Start(Model(), *dir_, {"--drain-seconds", "20"}));
  ASSERT_OK(server.WaitServing());
  ASSERT_OK_AND_ASSIGN(std::string neutral,
                       EncodeMeshDraco(world_->target_neutral, {0, 5}));
  ASSERT_OK_AND_ASSIGN(std::string frame,
                       EncodePositionsDraco(world_->frames[3]));
  RawStream stream(server.address());
  stream.Start(neutral);
  v1::RetargetResponse response;
  ASSERT_TRUE(stream.stream().Read(&response));  // started
  ASSERT_TRUE(response.has_started());
  server.Kill(SIGTERM);
  for (int i = 0;
       i < 250 && server.Log().find("draining 1 streams") == std::string::npos;
       ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_THAT(server.Log(), HasSubstr("draining 1 streams"));
  {  // New calls are refused while it drains.
    RawStream late(server.address());
    late.Start(neutral);
    const grpc::Status status = late.Finish();
    EXPECT_EQ(status.error_code(), grpc::UNAVAILABLE);
    EXPECT_THAT(status.error_message(), HasSubstr("shutting down"));
  }
  for (int f = 0; f < 20; ++f) ASSERT_TRUE(stream.Frame(f, frame));
  stream.End();
  int answered = 0;
  const grpc::Status status = stream.Finish(&answered);
  EXPECT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(answered, 20);
  EXPECT_TRUE(WaitForExit(server, 10)) << server.Log();
  EXPECT_EQ(server.Wait(), 0);
}

// Reads GetInfo's live figures.
v1::GetInfoResponse Info(v1::Retargeting::Stub& stub) {
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() +
                       std::chrono::seconds(10));
  v1::GetInfoRequest request;
  v1::GetInfoResponse response;
  EXPECT_TRUE(stub.GetInfo(&context, request, &response).ok());
  return response;
}

// A large target (40,000 vertices: 480 KB per float32 answer) on a model
// whose induced attention is linear in the target's size.
class LargeTargetTest : public ServiceTest {
 protected:
  static void SetUpTestSuite() {
    ServiceTest::SetUpTestSuite();
    TestModelOptions options;
    options.attention = "induced";
    ASSERT_OK(WriteTestModel(*world_, InducedModel(), options));
  }
  static std::string InducedModel() { return *dir_ + "/induced.nfdt"; }
  static Mesh LargeTarget() { return DomeMesh(200, 1.15); }
};

// Bound on what a stream that stops reading may add to the server's
// resident memory: its window (8 answers of 480 KB, their frames) plus
// gRPC's flow-control buffers, with room for allocator noise. An unbounded
// write queue grows by 480 KB per frame the client sends.
constexpr long long kStalledStreamRssBound = 96LL << 20;

TEST_F(LargeTargetTest,
       AClientThatStopsReadingIsEndedAndTheServerStaysBounded) {
  ServerProcess server;
  ASSERT_OK(server.Start(InducedModel(), *dir_,
                         {"--stream-idle-seconds", "2", "--max-in-flight", "8",
                          "--drain-seconds", "1"}));
  ASSERT_OK(server.WaitServing());
  auto stub = v1::Retargeting::NewStub(grpc::CreateChannel(
      server.address(), grpc::InsecureChannelCredentials()));
  ASSERT_OK_AND_ASSIGN(std::string neutral,
                       EncodeMeshDraco(LargeTarget(), {0, 5}));
  ASSERT_OK_AND_ASSIGN(std::string frame,
                       EncodePositionsDraco(world_->frames[5]));
  std::string id;
  {  // Registered, and streamed by a reading client, so the baseline holds
     // the target and the inference's working memory.
    auto start = std::chrono::steady_clock::now();
    RawStream stream(server.address());
    stream.Start(neutral);
    for (int f = 0; f < 16; ++f) stream.Frame(f, frame);
    stream.End();
    int answered = 0;
    ASSERT_TRUE(stream.Finish(&answered).ok());
    ASSERT_EQ(answered, 16);
    std::cout << "registration + 16 frames of a 40k-vertex target: "
              << SecondsSince(start) << " s\n";
    grpc::ClientContext context;
    v1::RegisterTargetRequest request;
    request.set_neutral_draco(neutral);
    v1::RegisterTargetResponse response;
    ASSERT_TRUE(stub->RegisterTarget(&context, request, &response).ok());
    id = response.target_id();
  }
  const long long baseline = server.ResidentBytes();
  ASSERT_GT(baseline, 0);

  RawStream stream(server.address());
  std::atomic<int> sent{0};
  const auto start = std::chrono::steady_clock::now();
  std::thread writer([&] {
    if (!stream.StartWithId(id)) return;
    for (int f = 0; f < 2000 && stream.Frame(f, frame); ++f) ++sent;
  });
  long long peak = baseline;
  bool seen_open = false, ended = false;
  while (SecondsSince(start) < 20) {
    peak = std::max(peak, server.ResidentBytes());
    const int open = Info(*stub).active_streams();
    seen_open = seen_open || open == 1;
    if (seen_open && open == 0) {
      ended = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  const double ended_after = SecondsSince(start);
  EXPECT_TRUE(ended) << "the stalled stream kept its slot";
  // Now read what is left: the answers the window held, then the status.
  int answered = 0;
  v1::RetargetResponse response;
  while (stream.stream().Read(&response)) answered += response.has_frame();
  writer.join();
  const grpc::Status status = stream.stream().Finish();
  std::printf(
      "stalled reader: %d frames sent, slot freed after %.1f s, %d answers "
      "read after; server RSS %.1f MiB -> peak %.1f MiB (+%.1f MiB, bound "
      "%lld MiB); status %d %s\n",
      sent.load(), ended_after, answered, baseline / 1048576.0,
      peak / 1048576.0, (peak - baseline) / 1048576.0,
      kStalledStreamRssBound >> 20, status.error_code(),
      status.error_message().c_str());
  // Only the window (and what gRPC had taken) was answered: reading paused.
  EXPECT_LE(answered, 2 * 8);
  EXPECT_LT(peak - baseline, kStalledStreamRssBound);
  EXPECT_EQ(status.error_code(), grpc::DEADLINE_EXCEEDED)
      << status.error_message();
  EXPECT_THAT(status.error_message(), HasSubstr("read no response"));

  // SIGTERM while another client stalls the same way: the process still
  // exits within --drain-seconds (1) plus the documented 5 s.
  RawStream stalled(server.address());
  std::thread stalled_writer([&] {
    if (!stalled.StartWithId(id)) return;
    for (int f = 0; f < 2000 && stalled.Frame(f, frame); ++f) {
    }
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const auto signalled = std::chrono::steady_clock::now();
  server.Kill(SIGTERM);
  EXPECT_TRUE(WaitForExit(server, 1 + 5 + 2)) << server.Log();
  std::printf("SIGTERM with a stalled stream open: exited after %.1f s\n",
              SecondsSince(signalled));
  EXPECT_EQ(server.Wait(), 0);
  stalled.context().TryCancel();
  stalled_writer.join();
}

// Milliseconds since `t`.
double MsSince(std::chrono::steady_clock::time_point t) {
  return 1000 * SecondsSince(t);
}

TEST_F(LargeTargetTest, LightCallsAnswerWhileLargeRegistrationsRun) {
  ServerProcess server;
  ASSERT_OK(server.Start(
      InducedModel(), *dir_,
      {"--registration-threads", "1", "--registration-queue", "5"}));
  ASSERT_OK(server.WaitServing());
  auto channel =
      grpc::CreateChannel(server.address(), grpc::InsecureChannelCredentials());
  auto stub = v1::Retargeting::NewStub(channel);
  auto health = grpc::health::v1::Health::NewStub(channel);
  ASSERT_OK_AND_ASSIGN(std::string small,
                       EncodeMeshDraco(world_->target_neutral, {0, 5}));
  std::string small_id;
  {
    grpc::ClientContext context;
    v1::RegisterTargetRequest request;
    request.set_neutral_draco(small);
    v1::RegisterTargetResponse response;
    ASSERT_TRUE(stub->RegisterTarget(&context, request, &response).ok());
    small_id = response.target_id();
  }
  ASSERT_OK_AND_ASSIGN(std::string frame,
                       EncodePositionsDraco(world_->frames[2]));

  // Four large registrations of another topology and a rig transfer onto a
  // fifth, each on its own connection.
  std::vector<std::string> large;
  for (int k = 0; k < 5; ++k) {
    ASSERT_OK_AND_ASSIGN(
        large.emplace_back(),
        EncodeMeshDraco(DomeMesh(330, 1.15 + 0.01 * k), {0, 5}));
  }
  std::atomic<int> heavy_running{5};
  std::vector<std::thread> heavy;
  std::vector<grpc::Status> heavy_status(5);
  for (int k = 0; k < 5; ++k) {
    heavy.emplace_back([&, k] {
      auto own = v1::Retargeting::NewStub(grpc::CreateCustomChannel(
          server.address(), grpc::InsecureChannelCredentials(), [k] {
            grpc::ChannelArguments args;
            args.SetInt("nfdt.heavy", k);  // a channel of its own
            return args;
          }()));
      const std::string* neutral = &large[k];
      grpc::ClientContext context;
      if (k < 4) {
        v1::RegisterTargetRequest request;
        request.set_neutral_draco(*neutral);
        v1::RegisterTargetResponse response;
        heavy_status[k] = own->RegisterTarget(&context, request, &response);
      } else {
        v1::TransferBlendshapesRequest request;
        request.set_neutral_draco(*neutral);
        auto reader = own->TransferBlendshapes(&context, request);
        v1::TransferBlendshapesResponse response;
        while (reader->Read(&response)) {
        }
        heavy_status[k] = reader->Finish();
      }
      --heavy_running;
    });
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));
  // One registration runs and five may wait: of four more calls at once,
  // those beyond the queue are refused at once (one that got in expires
  // after 1 s, and its work is skipped).
  std::atomic<int> refused{0};
  std::atomic<double> refused_ms{0};
  std::vector<std::thread> extras;
  for (int i = 0; i < 4; ++i) {
    extras.emplace_back([&] {
      grpc::ClientContext context;
      context.set_deadline(std::chrono::system_clock::now() +
                           std::chrono::seconds(1));
      v1::RegisterTargetRequest request;
      request.set_neutral_draco(small);
      v1::RegisterTargetResponse response;
      const auto t = std::chrono::steady_clock::now();
      const grpc::Status status =
          stub->RegisterTarget(&context, request, &response);
      if (status.error_code() == grpc::UNAVAILABLE) {
        ++refused;
        refused_ms = std::max(refused_ms.load(), MsSince(t));
        EXPECT_THAT(status.error_message(), HasSubstr("queue is full"));
      }
    });
  }
  for (std::thread& t : extras) t.join();

  double worst_health = 0, worst_info = 0, worst_frame = 0;
  int rounds = 0;
  const auto start = std::chrono::steady_clock::now();
  while (heavy_running.load() > 0 && SecondsSince(start) < 60) {
    auto t = std::chrono::steady_clock::now();
    {
      grpc::ClientContext context;
      grpc::health::v1::HealthCheckRequest request;
      grpc::health::v1::HealthCheckResponse response;
      EXPECT_TRUE(health->Check(&context, request, &response).ok());
    }
    worst_health = std::max(worst_health, MsSince(t));
    t = std::chrono::steady_clock::now();
    Info(*stub);
    worst_info = std::max(worst_info, MsSince(t));
    t = std::chrono::steady_clock::now();
    {
      RawStream stream(server.address());
      stream.StartWithId(small_id);
      stream.Frame(0, frame);
      v1::RetargetResponse response;
      while (stream.stream().Read(&response) && !response.has_frame()) {
      }
      EXPECT_TRUE(response.has_frame());
      worst_frame = std::max(worst_frame, MsSince(t));
      stream.End();
      stream.Finish();
    }
    if (heavy_running.load() > 0) ++rounds;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  const double heavy_seconds = SecondsSince(start);
  for (std::thread& t : heavy) t.join();
  // Which calls found the queue full depends on when their bytes arrived;
  // that some did, and only with UNAVAILABLE, does not.
  int heavy_ok = 0;
  for (int k = 0; k < 5; ++k) {
    if (heavy_status[k].error_code() == grpc::UNAVAILABLE) {
      ++refused;
      EXPECT_THAT(heavy_status[k].error_message(), HasSubstr("queue is full"));
    } else {
      EXPECT_TRUE(heavy_status[k].ok())
          << k << ": " << heavy_status[k].error_message();
      heavy_ok += heavy_status[k].ok();
    }
  }
  EXPECT_GT(refused.load(), 0);
  EXPECT_GE(heavy_ok, 3);
  std::printf(
      "under 4 registrations (108,900 vertices, other topology) and a rig "
      "transfer, %.1f s, %d rounds: worst health %.0f ms, GetInfo %.0f ms, "
      "new stream's first frame %.0f ms; %d heavy calls ok, %d calls refused "
      "(queue full), the slowest extra refusal in %.0f ms\n",
      heavy_seconds, rounds, worst_health, worst_info, worst_frame, heavy_ok,
      refused.load(), refused_ms.load());
  EXPECT_GT(rounds, 0);
  EXPECT_LT(worst_health, 1000);
  EXPECT_LT(worst_info, 1000);
  EXPECT_LT(worst_frame, 1000);
}

TEST_F(ServiceTest, MetricsEndpointCountsCallsFramesAndStreams) {
  ServerProcess server;
  ASSERT_OK(server.Start(Model(), *dir_, {"--metrics-listen", "127.0.0.1:0"}));
  ASSERT_OK(server.WaitServing());
  const int port = server.MetricsPort();
  ASSERT_GT(port, 0);
  const std::string before = HttpGet(port, "/metrics");
  ASSERT_THAT(before, HasSubstr("200 OK"));
  EXPECT_THAT(before, HasSubstr("text/plain; version=0.0.4"));
  EXPECT_EQ(Sample(before, "nfdt_streams_open"), 0);
  EXPECT_EQ(Sample(before, "nfdt_frames_total{method=\"Retarget\"}"), -1);
  EXPECT_GT(Sample(before, "process_resident_memory_bytes"), 1e6);
  EXPECT_EQ(Sample(before, "nfdt_executor_queued{executor=\"registration\"}"),
            0);

  ASSERT_OK_AND_ASSIGN(std::string neutral,
                       EncodeMeshDraco(world_->target_neutral, {0, 5}));
  ASSERT_OK_AND_ASSIGN(std::string frame,
                       EncodePositionsDraco(world_->frames[4]));
  RawStream stream(server.address());
  stream.Start(neutral);
  v1::RetargetResponse response;
  ASSERT_TRUE(stream.stream().Read(&response));
  for (int f = 0; f < 5; ++f) {
    ASSERT_TRUE(stream.Frame(f, frame));
    ASSERT_TRUE(stream.stream().Read(&response));
    ASSERT_TRUE(response.has_frame());
  }
  std::string during;
  for (int i = 0; i < 100; ++i) {  // the fifth write's completion may lag
    during = HttpGet(port, "/metrics");
    if (Sample(during, "nfdt_frames_total{method=\"Retarget\"}") == 5) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_EQ(Sample(during, "nfdt_streams_open"), 1);
  EXPECT_EQ(Sample(during, "nfdt_frames_total{method=\"Retarget\"}"), 5);
  EXPECT_EQ(Sample(during, "nfdt_frame_latency_seconds_count"), 5);
  EXPECT_EQ(Sample(during, "nfdt_registered_targets"), 2);
  EXPECT_EQ(Sample(during, "nfdt_batch_frames_sum"), 5);
  stream.End();
  ASSERT_TRUE(stream.Finish().ok());

  auto stub = v1::Retargeting::NewStub(grpc::CreateChannel(
      server.address(), grpc::InsecureChannelCredentials()));
  Info(*stub);
  std::string after;
  for (int i = 0; i < 100; ++i) {
    after = HttpGet(port, "/metrics");
    if (Sample(after, "nfdt_streams_open") == 0) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_EQ(Sample(after, "nfdt_streams_open"), 0);
  EXPECT_EQ(
      Sample(after, "nfdt_requests_total{method=\"Retarget\",code=\"OK\"}"), 1);
  EXPECT_GE(
      Sample(after, "nfdt_requests_total{method=\"GetInfo\",code=\"OK\"}"), 1);
  EXPECT_EQ(Sample(after,
                   "nfdt_request_duration_seconds_count{method="
                   "\"Retarget\"}"),
            1);
  EXPECT_THAT(HttpGet(port, "/other"), HasSubstr("404"));
}

// Eight streams at once, each on a target of its own (another topology,
// each a different neutral): the batcher puts frames of several targets
// into one engine call (the mean batch and the targets per call come from
// /metrics), and every frame has the bits it has when its target streams
// alone with one frame in flight (a batch of one each time).
TEST_F(ServiceTest, StreamsOnEightTargetsShareBatchesAndKeepTheirBits) {
  constexpr int kTargets = 8, kSequence = 24;
  ServerProcess server;
  ASSERT_OK(server.Start(Model(), *dir_,
                         {"--max-batch", "8", "--max-batch-wait-ms", "20",
                          "--metrics-listen", "127.0.0.1:0"}));
  ASSERT_OK(server.WaitServing());
  LoadOptions load;
  load.address = server.address();
  load.sequence.assign(world_->frames.begin(),
                       world_->frames.begin() + kSequence);
  for (int t = 0; t < kTargets; ++t) {
    load.targets.push_back(world_->target_neutral);
    load.targets.back().positions *= 1 + 0.03 * t;
  }
  load.window = 1;  // alone, one frame in flight: every batch is one frame
  ASSERT_OK_AND_ASSIGN(load.expected, SingleStreamAnswers(load));
  load.window = 0;
  load.streams = kTargets;
  const std::string before = HttpGet(server.MetricsPort(), "/metrics");
  ASSERT_OK_AND_ASSIGN(LoadResult r, RunLoad(load));
  const std::string after = HttpGet(server.MetricsPort(), "/metrics");
  for (const absl::Status& failure : r.failures) ADD_FAILURE() << failure;
  EXPECT_EQ(r.frames, kTargets * kSequence);
  EXPECT_EQ(r.out_of_order, 0);
  EXPECT_EQ(r.mismatched, 0);
  auto delta = [&](const std::string& series) {
    return Sample(after, series) - std::max(0.0, Sample(before, series));
  };
  const double batches = delta("nfdt_batch_frames_count");
  const double frames = delta("nfdt_batch_frames_sum");
  const double one_target = delta("nfdt_batch_targets_bucket{le=\"1\"}");
  std::printf(
      "%d streams on %d targets: %.0f frames in %.0f engine calls (mean "
      "batch %.2f), %.0f calls carrying several targets\n",
      kTargets, kTargets, frames, batches, frames / batches,
      batches - one_target);
  EXPECT_EQ(frames, kTargets * kSequence);
  EXPECT_GT(frames / batches, 1.0);
  EXPECT_GT(batches - one_target, 0);
}

// The soak of issue 27 at test size (bench/service's nfdt_bench_load --mode
// soak runs the full one: 64 streams of 600 frames on the default model):
// 64 streams at once of one 30-frame sequence, on four targets, on
// loopback. Every stream finishes, every frame is answered once and in
// order, with the bits of its target's single-stream run. Figures are
// printed, not asserted.
TEST_F(ServiceTest,
       SixtyFourStreamsAnswerEveryFrameInOrderWithSingleStreamBits) {
  constexpr int kStreams = 64, kTargets = 4, kSequence = 30;
  ServerProcess server;
  ASSERT_OK(server.Start(Model(), *dir_, {"--max-batch", "8"}));
  ASSERT_OK(server.WaitServing());
  LoadOptions load;
  load.address = server.address();
  load.sequence.assign(world_->frames.begin(),
                       world_->frames.begin() + kSequence);
  for (int t = 0; t < kTargets; ++t) {
    load.targets.push_back(world_->target_neutral);
    load.targets.back().positions *= 1 + 0.05 * t;
  }
  ASSERT_OK_AND_ASSIGN(load.expected, SingleStreamAnswers(load));
  load.streams = kStreams;
  ASSERT_OK_AND_ASSIGN(LoadResult r, RunLoad(load));
  std::printf(
      "%d streams x %d frames: %.1f s, %.0f fps, p50 %.1f ms, p99 %.1f ms, "
      "server peak RSS %.1f MiB\n",
      kStreams, kSequence, r.seconds, r.frames / r.seconds,
      Percentile(r.latency_ms, 0.5), Percentile(r.latency_ms, 0.99),
      server.PeakResidentBytes() / 1048576.0);
  for (const absl::Status& failure : r.failures) ADD_FAILURE() << failure;
  EXPECT_EQ(r.frames, kStreams * kSequence);
  EXPECT_EQ(r.out_of_order, 0);
  EXPECT_EQ(r.mismatched, 0);
}

// A whole character through the service (issue 28): the MakeHuman body of
// ../shared (decimetres, quads) retargeted with nfdt-client, frames of the
// default model's template, against the in-process engine on the same
// polygons and units. Its positions are first rounded to float32, as the
// wire's lossless Draco carries them (the registration moves up to 0.3 mm
// with that rounding), so both sides register the same mesh. Every output
// frame keeps the body below the head region (under 5.3 dm) to the bit.
TEST(WholeBodyServiceTest, RetargetsASequenceOntoTheWholeBody) {
  const std::string body_path =
      SharedDataDir() + "/makehuman/makehuman_character.obj";
  if (SharedDataDir().empty() || !fs::exists(body_path)) {
    GTEST_SKIP() << "no " << body_path << " (set NFDT_SHARED_DATA_DIR)";
  }
  const std::string dir =
      (fs::temp_directory_path() /
       ("nfdt_whole_body_service_" + std::to_string(getpid())))
          .string();
  fs::create_directories(dir + "/frames");
  ASSERT_OK_AND_ASSIGN(Mesh body, ReadMesh(body_path));
  body.positions = body.positions.cast<float>().cast<double>();
  const std::string target = dir + "/body.obj";
  ASSERT_OK(WriteMesh(target, body));
  const std::string model =
      std::string(NFDT_SOURCE_DIR) + "/models/default.nfdt";
  EngineOptions engine_options;
  engine_options.threads = 1;
  ASSERT_OK_AND_ASSIGN(auto engine, Engine::Load(model, engine_options));
  const Rig& rig = engine->template_rig();
  std::vector<Positions> frames;
  for (int k = 0; k < rig.num_shapes(); ++k) {
    frames.push_back(rig.shapes[k].positions);
    Mesh frame = rig.neutral;
    frame.positions = frames.back();
    ASSERT_OK(
        WriteMesh(absl::StrFormat("%s/frames/f_%04d.obj", dir, k), frame));
  }
  TargetOptions decimetres;
  decimetres.unit_mm = 100;
  ASSERT_OK_AND_ASSIGN(const std::string id,
                       engine->RegisterTarget(body, decimetres));
  ASSERT_OK_AND_ASSIGN(const std::vector<Positions> expected,
                       engine->Transfer(id, frames));

  ServerProcess server;
  ASSERT_OK(server.Start(model, dir));
  ASSERT_OK(server.WaitServing());
  std::string out, err;
  ASSERT_EQ(
      RunProcess({ClientBinary(), "retarget", "--server", server.address(),
                  "--target", target, "--target-units", "dm", "--frames",
                  dir + "/frames", "--out", dir + "/out", "--quiet"},
                 &out, &err),
      0)
      << err;
  double worst = 0;
  int body_rows = 0;
  for (int f = 0; f < static_cast<int>(frames.size()); ++f) {
    ASSERT_OK_AND_ASSIGN(
        Mesh got, ReadMesh(absl::StrFormat("%s/out/frame_%06d.obj", dir, f)));
    ASSERT_EQ(got.num_vertices(), body.num_vertices());
    EXPECT_TRUE(got.faces == body.faces) << "frame " << f;
    worst =
        std::max(worst, MaxDiff(got.positions, body.positions + expected[f]));
    body_rows = 0;
    for (int v = 0; v < body.num_vertices(); ++v) {
      if (body.positions(v, 1) >= 5.3) continue;
      ++body_rows;
      EXPECT_TRUE(got.positions.row(v) == body.positions.row(v))
          << "frame " << f << " moves body vertex " << v;
    }
  }
  std::cout << frames.size() << " frames onto " << body.num_vertices()
            << " vertices: max |client - engine| " << worst << " dm, "
            << body_rows << " body vertices still\n";
  // Draco's 14-bit frames and float32 displacements (dm: 1e-4 = 0.01 mm).
  EXPECT_LT(worst, 1e-4);
  EXPECT_GT(body_rows, 8000);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace nfdt::testing
