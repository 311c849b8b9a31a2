cmake_minimum_required(VERSION 3.25)
project(nfdt VERSION 0.1.0 LANGUAGES CXX C)

# Neural Facial Deformation Transfer: library, tools, service and clients.
# Every dependency comes from Debian 12 packages (deploy/install-deps.sh).

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
  set(CMAKE_C_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

option(NFDT_BUILD_TESTS "Build the test suite" ON)
option(NFDT_BUILD_SERVICE "Build the gRPC server and client" ON)

# Where large shared assets (the ICT head) live; tests skip when absent.
set(NFDT_SHARED_DATA_DIR "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH
    "Folder holding ict-facekit and other large test assets")

find_package(absl REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)

add_compile_options(-Wall -Wextra -Wno-unused-parameter -Wno-sign-compare)

include_directories(${CMAKE_SOURCE_DIR})

add_subdirectory(core)
add_subdirectory(training)
if(NFDT_BUILD_SERVICE)
  add_subdirectory(proto)
  add_subdirectory(server)
  add_subdirectory(client)
endif()
if(NFDT_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
add_subdirectory(bench)
add_subdirectory(fuzz)
