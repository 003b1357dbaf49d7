#!/usr/bin/env bash
# The store's bulk paths against a release server on loopback: `swoop library
# import` of a synthetic library into a fresh database, a restart (seconds to
# listening, the index's load and build as the server logs them, RSS), and
# `swoop library export` compared byte for byte with the file. With OLD set
# to another server binary, both run interleaved (OLD, then this build), so
# a before/after ratio survives a noisy machine.
#
#   cargo build --release --workspace --locked --bins && bash bench/store_bulk.sh
#   OLD=/tmp/old/target/release/swoop-server ROUNDS=2 bash bench/store_bulk.sh
#
# MANEUVERS (1,000,000) and DISTRIBUTION (clustered) choose the library.
set -euo pipefail
cd "$(dirname "$0")/.."
MANEUVERS=${MANEUVERS:-1000000}
DISTRIBUTION=${DISTRIBUTION:-clustered}
ROUNDS=${ROUNDS:-1}
NEW=${NEW:-target/release/swoop-server}
OLD=${OLD:-}
CLI=target/release/swoop
WORK=$(mktemp -d -t swoop-bulk-XXXXXX)
PID=
stop() { if [ -n "$PID" ]; then kill -TERM "$PID" 2>/dev/null || true; wait "$PID" 2>/dev/null || true; PID=; fi; }
trap 'stop; rm -rf "$WORK"' EXIT

# serve BIN: a server on ports 0 over $WORK/swoop.db; sets GRPC, PID, READY_S.
serve() {
  : >"$WORK/out"
  local t0
  t0=$(date +%s.%N)
  "$1" --database "sqlite://$WORK/swoop.db" --grpc-addr 127.0.0.1:0 --http-addr 127.0.0.1:0 \
    --workers 1 >"$WORK/out" 2>"$WORK/log" &
  PID=$!
  GRPC=
  for _ in $(seq 1 6000); do
    GRPC=$(sed -n 's/^swoop-server listening grpc=\([^ ]*\).*$/\1/p' "$WORK/out")
    [ -n "$GRPC" ] && break
    sleep 0.05
  done
  [ -n "$GRPC" ] || { cat "$WORK/log" >&2; exit 1; }
  READY_S=$(python3 -c "import time; print(f'{time.time() - $t0:.1f}')")
}
mib() { awk "/^$1/ {printf \"%d\", \$2 / 1024}" "/proc/$PID/status"; }
timed() { local t0; t0=$(date +%s.%N); "$@" >/dev/null; python3 -c "import time; print(f'{time.time() - $t0:.1f} s')"; }

round() {
  local name=$1 bin=$2
  rm -f "$WORK"/swoop.db*
  serve "$bin"
  echo "$name import: $(timed "$CLI" library import --server "http://$GRPC" "$WORK/library.json"), peak RSS $(mib VmHWM) MiB, load $(cut -d' ' -f1 /proc/loadavg)"
  stop
  serve "$bin"
  local loaded
  loaded=$(sed 's/\x1b\[[0-9;]*m//g' "$WORK/log" | grep -o 'loaded_s=[0-9.]* built_s=[0-9.]*' | head -1 || true)
  echo "$name start: listening after $READY_S s ($loaded), RSS $(mib VmRSS) MiB"
  echo "$name export: $(timed "$CLI" library export --server "http://$GRPC" "$WORK/export.json"), $(cmp -s "$WORK/library.json" "$WORK/export.json" && echo byte-identical || echo DIFFERENT)"
  rm -f "$WORK/export.json"
  stop
}

echo "== machine: $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg), $(date -u '+%F %H:%M') UTC, commit $(git rev-parse --short HEAD)"
"$CLI" library synth --maneuvers "$MANEUVERS" --distribution "$DISTRIBUTION" --seed 1 --out "$WORK/library.json" >/dev/null
echo "== library: $MANEUVERS $DISTRIBUTION maneuvers, $(du -m "$WORK/library.json" | cut -f1) MB"
for _ in $(seq 1 "$ROUNDS"); do
  if [ -n "$OLD" ]; then round old "$OLD"; fi
  round new "$NEW"
done
