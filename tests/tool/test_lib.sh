# Sourced by the tool tests: a scratch folder removed on exit ($work), and
# fail MESSAGE, which prints it and counts it in $failures (the exit code).
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
failures=0
fail() {
  echo "FAIL: $*" >&2
  failures=$((failures + 1))
}
