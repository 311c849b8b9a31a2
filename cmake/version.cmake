# Script mode (cmake -P), run at every build by the nfdt_version target:
# writes DST from SRC with NFDT_GIT_REVISION set to the source tree's commit
# (12 hex digits, "+dirty" when tracked files differ from it; "unknown"
# outside a git checkout). configure_file rewrites DST only when its text
# changes, so after a commit only the few files that include version.h
# recompile, and a model file or GetInfo never names a stale commit.
execute_process(COMMAND git rev-parse --short=12 HEAD
                WORKING_DIRECTORY ${SOURCE_DIR}
                OUTPUT_VARIABLE NFDT_GIT_REVISION
                OUTPUT_STRIP_TRAILING_WHITESPACE
                RESULT_VARIABLE head_status ERROR_QUIET)
if(NOT head_status EQUAL 0 OR NOT NFDT_GIT_REVISION)
  set(NFDT_GIT_REVISION "unknown")
else()
  execute_process(COMMAND git diff --quiet HEAD --
                  WORKING_DIRECTORY ${SOURCE_DIR}
                  RESULT_VARIABLE dirty ERROR_QUIET)
  if(dirty EQUAL 1)
    string(APPEND NFDT_GIT_REVISION "+dirty")
  endif()
endif()
set(PROJECT_VERSION ${VERSION})
configure_file(${SRC} ${DST} @ONLY)
