#!/usr/bin/env bash
# The scale issue's service figures against the release server on loopback:
# a 1,000,000-maneuver clustered library imported and exported (streamed),
# the index built at start and the server's memory with it loaded, and
# `swoop bench lookup` sequential, closed loop and open loop (5,000/s for
# 30 s, idle and with a training job running), then the closed loop on a
# 32-maneuver library for comparison. Prints what BENCHMARKS.md records,
# with the share of the CPU the hypervisor took (steal) during each step.
#
#   cargo build --release --workspace --locked --bins && bash bench/scale.sh
#
# MANEUVERS (1,000,000) and DISTRIBUTION (clustered) override the library.
# Needs curl and python3. The load generator shares the 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
MANEUVERS=${MANEUVERS:-1000000}
DISTRIBUTION=${DISTRIBUTION:-clustered}
BIN=target/release/swoop-server
CLI=target/release/swoop
WORK=$(mktemp -d -t swoop-scale-XXXXXX)
PID=
stop() { if [ -n "$PID" ]; then kill -TERM "$PID" 2>/dev/null || true; wait "$PID" 2>/dev/null || true; PID=; fi; }
trap 'stop; rm -rf "$WORK"' EXIT

# start [fresh]: a server on ports 0 (a fresh database with `fresh`); sets
# HTTP, GRPC, PID and READY_S (seconds from exec to listening).
start() {
  stop
  [ "${1:-}" = fresh ] && rm -f "$WORK"/swoop.db*
  : >"$WORK/out"
  local t0
  t0=$(date +%s.%N)
  "$BIN" --database "sqlite://$WORK/swoop.db" --grpc-addr 127.0.0.1:0 --http-addr 127.0.0.1:0 \
    --workers 1 --max-queue-wait-s 1 >"$WORK/out" 2>"$WORK/log" &
  PID=$!
  HTTP=
  for _ in $(seq 1 3000); do
    HTTP=$(sed -n 's/^swoop-server listening .*http=\([^ ]*\).*$/\1/p' "$WORK/out")
    GRPC=$(sed -n 's/^swoop-server listening grpc=\([^ ]*\).*$/\1/p' "$WORK/out")
    [ -n "$HTTP" ] && break
    sleep 0.05
  done
  [ -n "$HTTP" ] || { cat "$WORK/log" >&2; exit 1; }
  READY_S=$(python3 -c "import time; print(f'{time.time() - $t0:.2f}')")
}
rss_mib() { awk '/^VmRSS/ {printf "%d", $2 / 1024}' "/proc/$PID/status"; }
hwm_mib() { awk '/^VmHWM/ {printf "%d", $2 / 1024}' "/proc/$PID/status"; }
# The server log's first line matching $1, without the text format's colours.
logged() { sed 's/\x1b\[[0-9;]*m//g' "$WORK/log" | grep -o "$1" | head -1 || true; }
timed() { local t0; t0=$(date +%s.%N); "$@" >/dev/null; python3 -c "import time; print(f'{time.time() - $t0:.1f} s')"; }
# The CPU's total and stolen ticks so far (/proc/stat): on a VM, time the
# hypervisor gave to others, which no build can win back.
ticks() { awk '/^cpu / {print $2+$3+$4+$5+$6+$7+$8+$9, $9}' /proc/stat; }
steal_since() { echo "$1 $(ticks)" | awk '{d = $3 - $1; printf "%.0f %%", (d > 0 ? 100 * ($4 - $2) / d : 0)}'; }
bench() {
  local before; before=$(ticks)
  "$CLI" bench lookup --server "http://$GRPC" --states "$WORK/library.json" --shuffle --reach-eps 3 --json "$@" |
    python3 -c 'import json, sys
r = json.load(sys.stdin); l = r["latency_ms"]
print("%.0f/s, p50 %s ms, p90 %s ms, p99 %s ms, p99.9 %s ms, max %s ms, %s ok, errors %s, %s confident" % (
    r["achieved_rate_per_s"], l["p50"], l["p90"], l["p99"], l["p999"], l["max"], r["ok"], r["errors"], r["confident"]))' |
    tr -d '\n'
  echo ", steal $(steal_since "$before")"
}

echo "== machine: $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg), $(date -u '+%F %H:%M') UTC, commit $(git rev-parse --short HEAD)"
echo "== synth: $MANEUVERS $DISTRIBUTION maneuvers: $(timed "$CLI" library synth --maneuvers "$MANEUVERS" --distribution "$DISTRIBUTION" --seed 1 --out "$WORK/library.json"), $(du -m "$WORK/library.json" | cut -f1) MB"
start fresh
IMPORT_TICKS=$(ticks)
echo "== import (swoop library import, streamed gRPC): $(timed "$CLI" library import --server "http://$GRPC" "$WORK/library.json"); server RSS $(rss_mib) MiB, peak $(hwm_mib) MiB, steal $(steal_since "$IMPORT_TICKS")"
logged 'library imported[^"]*'
# The import leaves its R*Tree rows and its WAL's checkpoint to the background:
# wait for both (the fill ends with a checkpoint of its own) before the export.
for _ in $(seq 1 600); do
  [ "$(sed 's/\x1b\[[0-9;]*m//g' "$WORK/log" | grep -c 'checkpointed into the database file')" -ge 2 ] && break
  sleep 0.2
done
echo "   after it, in the background: $(logged 'R\*Tree filled in[^"]*')"

echo "== export (swoop library export): $(timed "$CLI" library export --server "http://$GRPC" "$WORK/export.json"); identical: $(cmp -s "$WORK/library.json" "$WORK/export.json" && echo yes || echo NO)"
rm -f "$WORK/export.json"
start
echo "== restart with the library: listening after $READY_S s; RSS $(rss_mib) MiB, peak $(hwm_mib) MiB"
logged 'state index loaded[^"]*'
echo "== sequential, one connection, 5,000 lookups: $(bench --sequential 5000)"
echo "== closed loop, 64 in flight over 4 connections, 300,000 lookups: $(bench --concurrency 64 --requests 300000)"
echo "== open loop, 5,000/s for 30 s: $(bench --rate 5000 --duration 30)"
# 800 iterations: the job learns through the whole 30 s window (the default 200 end after ~10 s).
curl -fsS "http://$HTTP/v1/jobs" -H 'Content-Type: application/json' -d '{"spec": {"catalog": "standard", "iterations": 800}}' >/dev/null
sleep 2
echo "== open loop, 5,000/s for 30 s, a training job running: $(bench --rate 5000 --duration 30)"
echo "   job: $(curl -fsS "http://$HTTP/v1/jobs" | python3 -c 'import json,sys; j=json.load(sys.stdin)["jobs"][0]; print(j.get("state"), j.get("progress"))' || echo unknown)"
"$CLI" library synth --maneuvers 32 --distribution "$DISTRIBUTION" --seed 1 --out "$WORK/small.json" >/dev/null
start fresh
"$CLI" library import --server "http://$GRPC" "$WORK/small.json" >/dev/null
cp "$WORK/small.json" "$WORK/library.json"
echo "== closed loop on 32 maneuvers, 64 in flight, 300,000 lookups: $(bench --concurrency 64 --requests 300000)"
