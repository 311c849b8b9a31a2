#!/usr/bin/env bash
# Installs every system package NFDT needs, from Debian 12 (bookworm), with apt.
# Idempotent and non-interactive: run it on a fresh machine, in CI and in the
# Dockerfile's build stage. This is the project's only package list.
# The Dockerfile's runtime stage needs no list of its own: it copies the shared
# libraries that `ldd` names for the two binaries.
set -euo pipefail

build_packages=(
  # toolchain
  build-essential cmake ninja-build pkg-config ccache git ca-certificates
  clang-format
  # libFuzzer targets (fuzz/, scripts/sanitize.sh fuzz): clang 14 and its
  # runtime libraries (libclang_rt.fuzzer)
  clang libclang-rt-14-dev
  # libraries (see ../ARCHITECTURE layers)
  libtorch-dev
  # the system BLAS (libblas.so.3) LibTorch's CPU matrix products run on: with
  # only the ATLAS that libceres-dev pulls in, 4 blocks of width 256 over 1k
  # vertices take about 1 s on 2 cores; OpenBLAS (OpenMP build, the same
  # runtime as LibTorch's threads) about 0.14 s. Its alternative outranks ATLAS.
  libopenblas0-openmp
  libgrpc++-dev protobuf-compiler-grpc protobuf-compiler libprotobuf-dev
  libeigen3-dev libdraco-dev libceres-dev libopenmesh-dev libabsl-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libtinygltf-dev nlohmann-json3-dev libstb-dev
  # nfdt-server's Prometheus endpoint (--metrics-listen, issue 27)
  libmicrohttpd-dev
  # Blender add-on and its tests (issue 9): stubs from grpc_python_plugin
  blender python3-grpcio python3-protobuf zip
  # test certificates for the TLS integration tests
  openssl
)

packages=("${build_packages[@]}")
# The CUDA image variant (Dockerfile, VARIANT=cuda) also needs NVIDIA's CUDA
# toolkit, from NVIDIA's apt repository that the Dockerfile configures.
if [[ "${NFDT_VARIANT:-cpu}" == "cuda" ]]; then
  packages+=("cuda-toolkit-${NFDT_CUDA_PACKAGE_VERSION:-12-6}")
fi
# Offline validation of the Kubernetes manifests uses npm. Some images ship a
# newer Node.js with npm built in, which conflicts with Debian's npm package.
if ! command -v npm >/dev/null 2>&1; then packages+=(nodejs npm); fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

SUDO=""
if [[ "$(id -u)" -ne 0 ]]; then SUDO="sudo"; fi
if [[ ${#missing[@]} -eq 0 ]]; then
  echo "install-deps: all ${#packages[@]} packages already installed"
else
  export DEBIAN_FRONTEND=noninteractive
  echo "install-deps: installing ${#missing[@]} packages: ${missing[*]}"
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# npm packages of the offline deployment checks (tests/deploy), pinned by
# deploy/validate/package-lock.json; skipped when the lock is unchanged.
validate_dir="$(cd "$(dirname "$0")" && pwd)/validate"
if [[ -f "$validate_dir/package-lock.json" ]]; then
  stamp="$validate_dir/node_modules/.package-lock.json"
  if [[ ! -f "$stamp" || "$validate_dir/package-lock.json" -nt "$stamp" ]]; then
    echo "install-deps: npm ci --prefix $validate_dir"
    npm ci --prefix "$validate_dir" --no-audit --no-fund --loglevel=error
  fi
fi
echo "install-deps: done"
