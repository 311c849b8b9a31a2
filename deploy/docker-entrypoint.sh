#!/usr/bin/env bash
# Container entrypoint: maps the NFDT_* environment (docs/operations.md has the
# table) to nfdt-server flags, checks the files they name, then execs the
# server so it is PID 1 and receives SIGTERM (graceful drain) directly.
#
#   docker run nfdt                       -> nfdt-server with flags from env
#   docker run nfdt --threads=8           -> same, extra flags appended
#   docker run nfdt nfdt-client health    -> any other command runs as given
#
# NFDT_ENTRYPOINT_DRY_RUN=1 prints the server command line (one argument per
# line) instead of running it; tests/deploy checks those flags against
# `nfdt-server --help`.
set -euo pipefail

server_bin="${NFDT_SERVER_BIN:-nfdt-server}"

# A first argument that is not a flag is a command of its own.
if [[ $# -gt 0 && "$1" != -* ]]; then
  exec "$@"
fi

die() {
  echo "docker-entrypoint: $*" >&2
  exit 64
}

need_file() {  # need_file VAR path
  [[ -r "$2" ]] || die "$1=$2: file not found or not readable"
}

port="${NFDT_PORT:-50051}"
[[ "$port" =~ ^[0-9]+$ && "$port" -ge 1 && "$port" -le 65535 ]] ||
  die "NFDT_PORT=$port: expected a port number 1-65535"
listen="${NFDT_LISTEN:-0.0.0.0:${port}}"
model="${NFDT_MODEL:-/opt/nfdt/models/default.nfdt}"
device="${NFDT_DEVICE:-cpu}"

args=("--listen=${listen}" "--model=${model}" "--device=${device}")

if [[ -n "${NFDT_THREADS:-}" ]]; then
  [[ "$NFDT_THREADS" =~ ^[0-9]+$ ]] ||
    die "NFDT_THREADS=$NFDT_THREADS: expected a whole number (0: all cores)"
  args+=("--threads=${NFDT_THREADS}")
fi

if [[ -n "${NFDT_DRAIN_SECONDS:-}" ]]; then
  [[ "$NFDT_DRAIN_SECONDS" =~ ^[0-9]+([.][0-9]+)?$ ]] ||
    die "NFDT_DRAIN_SECONDS=$NFDT_DRAIN_SECONDS: expected seconds"
  args+=("--drain-seconds=${NFDT_DRAIN_SECONDS}")
fi

# Without TLS and a token the server only binds loopback; a cluster that
# protects the pod network otherwise (NetworkPolicy, mesh) says so here.
if [[ "${NFDT_ALLOW_INSECURE_REMOTE:-0}" == "1" ]]; then
  args+=("--allow-insecure-remote")
fi

# Prometheus text endpoint (GET /metrics), e.g. 0.0.0.0:9090.
if [[ -n "${NFDT_METRICS_LISTEN:-}" ]]; then
  args+=("--metrics-listen=${NFDT_METRICS_LISTEN}")
fi

# The token: a file (a mounted Secret, preferred) or NFDT_TOKEN, which the
# server reads from its environment itself, so it never shows in `ps`.
if [[ -n "${NFDT_TOKEN_FILE:-}" ]]; then
  args+=("--token-file=${NFDT_TOKEN_FILE}")
fi

# TLS: certificate and key together; a client CA turns on mutual TLS.
if [[ -n "${NFDT_TLS_CERT:-}" || -n "${NFDT_TLS_KEY:-}" ]]; then
  [[ -n "${NFDT_TLS_CERT:-}" && -n "${NFDT_TLS_KEY:-}" ]] ||
    die "NFDT_TLS_CERT and NFDT_TLS_KEY must be set together"
  args+=("--tls-cert=${NFDT_TLS_CERT}" "--tls-key=${NFDT_TLS_KEY}")
fi
if [[ -n "${NFDT_TLS_CLIENT_CA:-}" ]]; then
  [[ -n "${NFDT_TLS_CERT:-}" ]] ||
    die "NFDT_TLS_CLIENT_CA needs NFDT_TLS_CERT and NFDT_TLS_KEY"
  args+=("--tls-client-ca=${NFDT_TLS_CLIENT_CA}")
fi

if [[ "${NFDT_ENTRYPOINT_DRY_RUN:-0}" == "1" ]]; then
  printf '%s\n' "$server_bin" "${args[@]}" "$@"
  exit 0
fi

need_file NFDT_MODEL "$model"
[[ -z "${NFDT_TOKEN_FILE:-}" ]] || need_file NFDT_TOKEN_FILE "$NFDT_TOKEN_FILE"
[[ -z "${NFDT_TLS_CERT:-}" ]] || need_file NFDT_TLS_CERT "$NFDT_TLS_CERT"
[[ -z "${NFDT_TLS_KEY:-}" ]] || need_file NFDT_TLS_KEY "$NFDT_TLS_KEY"
[[ -z "${NFDT_TLS_CLIENT_CA:-}" ]] ||
  need_file NFDT_TLS_CLIENT_CA "$NFDT_TLS_CLIENT_CA"

exec "$server_bin" "${args[@]}" "$@"
