// PLY, OFF and STL files through ReadMesh (OpenMesh reads from a path, so
// the input is written to a file first): the first byte picks the format
// (0 ply, 1 off, 2 stl, modulo 3), the rest is the file. Properties: a read
// mesh validates and stays within the limits.
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <string>

#include "core/io/mesh_io.h"
#include "fuzz/fuzz_target.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  static const char* kExtensions[] = {"ply", "off", "stl"};
  // One folder per process, removed at exit.
  struct Folder {
    std::string path = (std::filesystem::temp_directory_path() /
                        ("nfdt_fuzz_openmesh." + std::to_string(getpid())))
                           .string();
    Folder() { std::filesystem::create_directories(path); }
    ~Folder() {
      std::error_code ec;
      std::filesystem::remove_all(path, ec);
    }
  };
  static const Folder folder;
  const std::string path = folder.path + "/input." + kExtensions[data[0] % 3];
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) return 0;
  std::fwrite(data + 1, 1, size - 1, f);
  std::fclose(f);
  nfdt::ReadLimits limits;
  limits.max_vertices = 100'000;
  limits.max_faces = 100'000;
  absl::StatusOr<nfdt::Mesh> mesh = nfdt::ReadMesh(path, limits);
  if (mesh.ok()) {
    NFDT_FUZZ_CHECK(mesh->Validate().ok());
    NFDT_FUZZ_CHECK(mesh->num_vertices() <= limits.max_vertices);
    NFDT_FUZZ_CHECK(mesh->num_faces() <= limits.max_faces);
  }
  std::remove(path.c_str());
  return 0;
}
