// PC2 point caches: a 32-byte header ("POINTCACHE2\0", version 1, point
// count, start frame, sample rate, frame count) then float32 x y z per point
// per frame, little-endian.
#include <cmath>
#include <cstdio>
#include <cstring>

#include "absl/strings/str_cat.h"
#include "core/base/files.h"
#include "core/base/status_macros.h"
#include "core/io/io_internal.h"
#include "core/io/mesh_io.h"

namespace nfdt {
namespace {

constexpr char kMagic[12] = "POINTCACHE2";
constexpr size_t kHeaderBytes = 32;

template <typename T>
T Load(const char* p) {
  T value;
  std::memcpy(&value, p, sizeof(T));
  return value;
}

template <typename T>
void Store(T value, std::string* out) {
  out->append(reinterpret_cast<const char*>(&value), sizeof(T));
}

absl::StatusOr<PointCacheInfo> ParseHeader(const std::string& bytes,
                                           const std::string& path,
                                           const ReadLimits& limits) {
  if (bytes.size() < kHeaderBytes) {
    return absl::DataLossError(
        absl::StrCat(path, ": point cache is ", bytes.size(),
                     " bytes, shorter than its 32-byte header (truncated?)"));
  }
  if (std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": not a PC2 point cache (bad signature)"));
  }
  const int32_t version = Load<int32_t>(bytes.data() + 12);
  PointCacheInfo info;
  info.num_points = Load<int32_t>(bytes.data() + 16);
  info.start_frame = Load<float>(bytes.data() + 20);
  info.sample_rate = Load<float>(bytes.data() + 24);
  info.num_frames = Load<int32_t>(bytes.data() + 28);
  if (version != 1) {
    return absl::InvalidArgumentError(absl::StrCat(
        path, ": point cache version ", version, ", only version 1 is known"));
  }
  if (info.num_points <= 0 || info.num_frames < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": point cache header has ", info.num_points,
                     " points and ", info.num_frames, " frames"));
  }
  NFDT_RETURN_IF_ERROR(
      CheckLimit(path, info.num_points, limits.max_vertices, "points"));
  NFDT_RETURN_IF_ERROR(
      CheckLimit(path, info.num_frames, limits.max_frames, "frames"));
  NFDT_RETURN_IF_ERROR(
      CheckLimit(path, static_cast<int64_t>(info.num_points) * info.num_frames,
                 limits.max_total_vertices, "vertices over all frames"));
  return info;
}

}  // namespace

absl::StatusOr<PointCacheInfo> ReadPointCacheInfo(const std::string& path,
                                                  const ReadLimits& limits) {
  // Only the header: a cache may hold thousands of frames.
  if (!FileExists(path)) {
    return absl::NotFoundError(absl::StrCat(path, ": no such file"));
  }
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (f == nullptr) {
    return absl::PermissionDeniedError(absl::StrCat(path, ": cannot open"));
  }
  std::string header(kHeaderBytes, '\0');
  header.resize(std::fread(header.data(), 1, kHeaderBytes, f));
  std::fclose(f);
  return ParseHeader(header, path, limits);
}

namespace io_internal {

absl::StatusOr<std::vector<Positions>> ParsePointCache(
    const std::string& bytes, const std::string& path,
    const ReadLimits& limits) {
  NFDT_ASSIGN_OR_RETURN(PointCacheInfo info, ParseHeader(bytes, path, limits));
  const uint64_t floats = static_cast<uint64_t>(info.num_points) * 3 *
                          static_cast<uint64_t>(info.num_frames);
  const uint64_t want = kHeaderBytes + floats * sizeof(float);
  if (bytes.size() != want) {
    return absl::DataLossError(absl::StrCat(
        path, ": point cache of ", info.num_frames, " frames of ",
        info.num_points, " points should be ", want, " bytes but is ",
        bytes.size(), bytes.size() < want ? " (truncated)" : ""));
  }
  std::vector<Positions> frames(info.num_frames);
  const char* p = bytes.data() + kHeaderBytes;
  for (int f = 0; f < info.num_frames; ++f) {
    Positions& frame = frames[f];
    frame.resize(info.num_points, 3);
    for (int i = 0; i < info.num_points * 3; ++i, p += sizeof(float)) {
      const float x = Load<float>(p);
      if (!std::isfinite(x)) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": frame ", f, " point ", i / 3,
                         " has a non-finite coordinate"));
      }
      frame.data()[i] = x;
    }
  }
  return frames;
}

}  // namespace io_internal

absl::StatusOr<std::vector<Positions>> ReadPointCache(
    const std::string& path, const ReadLimits& limits) {
  NFDT_RETURN_IF_ERROR(limits.Validate());
  NFDT_ASSIGN_OR_RETURN(std::string bytes,
                        io_internal::ReadFileBounded(path, limits));
  return io_internal::ParsePointCache(bytes, path, limits);
}

absl::Status WritePointCache(const std::string& path,
                             const std::vector<Positions>& frames,
                             double start_frame, double sample_rate) {
  if (frames.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": a point cache needs at least one frame"));
  }
  const Eigen::Index n = frames[0].rows();
  if (n == 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": frames have no vertices"));
  }
  for (size_t f = 0; f < frames.size(); ++f) {
    if (frames[f].rows() != n) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": frame ", f, " has ", frames[f].rows(),
                       " vertices, frame 0 has ", n));
    }
    auto [v, a] = FindNonFinite(frames[f]);
    if (v >= 0) {
      return absl::InvalidArgumentError(absl::StrCat(
          path, ": frame ", f, " vertex ", v, " has a non-finite coordinate"));
    }
  }
  std::string out;
  out.reserve(kHeaderBytes + frames.size() * n * 3 * sizeof(float));
  out.append(kMagic, sizeof(kMagic));
  Store<int32_t>(1, &out);
  Store<int32_t>(static_cast<int32_t>(n), &out);
  Store<float>(static_cast<float>(start_frame), &out);
  Store<float>(static_cast<float>(sample_rate), &out);
  Store<int32_t>(static_cast<int32_t>(frames.size()), &out);
  for (const Positions& frame : frames) {
    for (Eigen::Index i = 0; i < frame.size(); ++i) {
      Store<float>(static_cast<float>(frame.data()[i]), &out);
    }
  }
  return WriteFileAtomically(path, out);
}

}  // namespace nfdt
