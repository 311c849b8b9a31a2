#include "core/base/files.h"

#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <mutex>
#include <set>
#include <thread>

#include "core/base/credentials.h"
#include "core/base/parallel.h"
#include "core/base/progress.h"
#include "tests/testing/status_matchers.h"

namespace nfdt {
namespace {

using ::nfdt::testing::StatusIs;

TEST(FilesTest, AtomicWriteReplacesAndLeavesNoTemporary) {
  const std::string dir = ::testing::TempDir() + "/files_test";
  std::filesystem::remove_all(dir);
  const std::string path = dir + "/sub/out.txt";
  ASSERT_OK(WriteFileAtomically(path, "first"));
  ASSERT_OK(WriteFileAtomically(path, "second"));
  ASSERT_OK_AND_ASSIGN(std::string text, ReadFileToString(path));
  EXPECT_EQ(text, "second");
  int entries = 0;
  for (auto& e : std::filesystem::directory_iterator(dir + "/sub")) {
    (void)e;
    ++entries;
  }
  EXPECT_EQ(entries, 1);
}

TEST(FilesTest, MissingFileIsNotFoundAndNamed) {
  EXPECT_THAT(ReadFileToString("/nonexistent/x.obj"),
              StatusIs(absl::StatusCode::kNotFound,
                       ::testing::HasSubstr("/nonexistent/x.obj")));
}

TEST(FilesTest, ExtensionAndStem) {
  EXPECT_EQ(FileExtension("a/b/Face.OBJ"), "obj");
  EXPECT_EQ(FileStem("a/b/mouthSmile_L.obj"), "mouthSmile_L");
  EXPECT_EQ(FileExtension("noext"), "");
}

TEST(CredentialsTest, TokenFromFileTrimmedElseEnvironment) {
  const std::string path = ::testing::TempDir() + "/token_test";
  ASSERT_OK(WriteFileAtomically(path, "s3cret \r\n"));
  setenv("NFDT_TOKEN", "from-env", 1);
  ASSERT_OK_AND_ASSIGN(std::string token, ReadBearerToken(path));
  EXPECT_EQ(token, "s3cret");
  ASSERT_OK_AND_ASSIGN(token, ReadBearerToken(""));
  EXPECT_EQ(token, "from-env");
  unsetenv("NFDT_TOKEN");
  ASSERT_OK_AND_ASSIGN(token, ReadBearerToken(""));
  EXPECT_EQ(token, "");
  EXPECT_THAT(ReadBearerToken("/nonexistent/token"),
              StatusIs(absl::StatusCode::kNotFound,
                       ::testing::HasSubstr("/nonexistent/token")));
  ASSERT_OK_AND_ASSIGN(std::string none, ReadOptionalFile(""));
  EXPECT_EQ(none, "");
}

TEST(ParallelTest, VisitsEveryIndexOnce) {
  std::vector<int> hits(1000, 0);
  ParallelFor(
      0, 1000, [&](int i) { hits[i]++; }, 4);
  for (int h : hits) EXPECT_EQ(h, 1);
}

TEST(ParallelTest, AllCoresMeansTheThreadBudget) {
  // A budget of one thread: "all cores" runs on the caller alone, an
  // explicit count still gets its threads.
  SetThreadBudget(1);
  EXPECT_EQ(ThreadBudget(), 1);
  std::mutex mutex;
  std::condition_variable all_arrived;
  std::set<std::thread::id> ids;
  // Index 0 waits 200 ms for a second thread, which a budget of one never
  // starts.
  ParallelFor(0, 16, [&](int i) {
    std::unique_lock<std::mutex> lock(mutex);
    ids.insert(std::this_thread::get_id());
    all_arrived.notify_all();
    if (i == 0) {
      all_arrived.wait_for(lock, std::chrono::milliseconds(200),
                           [&] { return ids.size() >= 2; });
    }
  });
  EXPECT_EQ(ids.size(), 1u);
  EXPECT_EQ(*ids.begin(), std::this_thread::get_id());
  // Three threads asked for: each call holds its index until three threads
  // have arrived (or 10 s pass), so the first three indices go to three.
  ids.clear();
  ParallelFor(
      0, 16,
      [&](int) {
        std::unique_lock<std::mutex> lock(mutex);
        ids.insert(std::this_thread::get_id());
        all_arrived.notify_all();
        all_arrived.wait_for(lock, std::chrono::seconds(10),
                             [&] { return ids.size() >= 3; });
      },
      3);
  EXPECT_EQ(ids.size(), 3u);
  SetThreadBudget(0);  // back to every hardware thread
  EXPECT_EQ(ThreadBudget(), HardwareThreads());
}

TEST(ProgressTest, FormatsDurationsAndEta) {
  EXPECT_EQ(FormatDuration(12.34), "12.3s");
  EXPECT_EQ(FormatDuration(185), "3m05s");
  EXPECT_EQ(FormatDuration(3725), "1h02m");
  Progress p;
  p.stage = "datagen";
  p.done = 1;
  p.total = 4;
  p.elapsed_s = 2;
  p.eta_s = 6;
  EXPECT_EQ(FormatProgress(p), "datagen 1/4 (25%) 2.0s elapsed, ETA 6.0s");
}

}  // namespace
}  // namespace nfdt
