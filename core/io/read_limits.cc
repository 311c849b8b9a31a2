#include "core/io/read_limits.h"

#include <filesystem>

#include "absl/strings/str_cat.h"
#include "core/base/files.h"
#include "core/io/io_internal.h"

namespace nfdt {

absl::Status ReadLimits::Validate() const {
  const std::pair<const char*, int64_t> fields[] = {
      {"max_file_bytes", max_file_bytes},
      {"max_vertices", max_vertices},
      {"max_faces", max_faces},
      {"max_face_corners", max_face_corners},
      {"max_shapes", max_shapes},
      {"max_frames", max_frames},
      {"max_total_vertices", max_total_vertices},
  };
  for (const auto& [name, value] : fields) {
    if (value <= 0) {
      return absl::InvalidArgumentError(
          absl::StrCat("ReadLimits: ", name, " is ", value, ", must be > 0"));
    }
  }
  return absl::OkStatus();
}

absl::Status CheckLimit(const std::string& what, int64_t count, int64_t limit,
                        const char* noun) {
  if (count <= limit) return absl::OkStatus();
  return absl::ResourceExhaustedError(absl::StrCat(
      what, ": ", count, " ", noun, ", over the limit of ", limit));
}

namespace io_internal {

absl::StatusOr<std::string> ReadFileBounded(const std::string& path,
                                            const ReadLimits& limits) {
  std::error_code ec;
  const uintmax_t size = std::filesystem::file_size(path, ec);
  if (!ec) {
    absl::Status s = CheckLimit(path, static_cast<int64_t>(size),
                                limits.max_file_bytes, "bytes");
    if (!s.ok()) return s;
  }
  return ReadFileToString(path);
}

}  // namespace io_internal
}  // namespace nfdt
