#!/usr/bin/env bash
# The paper's Fig. 7, done better: exact lookup latency (p50, p99) against
# library size, 10 to 1,000,000 maneuvers in decades, for the clustered and
# uniform synthetic libraries, in-process (the index alone) and over gRPC
# (one vehicle's sequential lookups against the release server on
# loopback). Writes bench/fig7/fig7.jsonl, fig7.md (the table BENCHMARKS.md
# shows) and fig7.svg.
#
#   cargo build --release --workspace --locked --bins --examples && bash bench/fig7.sh
#
# SIZES, DISTRIBUTIONS, LOOKUPS (in-process), SEQUENTIAL (gRPC) override the
# defaults. States are stored ones moved by up to 3 ε (`--reach-eps 3`).
set -euo pipefail
cd "$(dirname "$0")/.."
SIZES=${SIZES:-"10 100 1000 10000 100000 1000000"}
DISTRIBUTIONS=${DISTRIBUTIONS:-"clustered uniform"}
LOOKUPS=${LOOKUPS:-20000}
SEQUENTIAL=${SEQUENTIAL:-5000}
BIN=target/release/swoop-server
CLI=target/release/swoop
LATENCY=target/release/examples/index_latency
OUT=bench/fig7
WORK=$(mktemp -d -t swoop-fig7-XXXXXX)
PID=
stop() { if [ -n "$PID" ]; then kill -TERM "$PID" 2>/dev/null || true; wait "$PID" 2>/dev/null || true; PID=; fi; }
trap 'stop; rm -rf "$WORK"' EXIT
mkdir -p "$OUT"
: >"$OUT/fig7.jsonl"

# start: a server on ports 0 with a fresh database; sets GRPC and PID.
start() {
  stop
  rm -f "$WORK"/swoop.db*
  "$BIN" --database "sqlite://$WORK/swoop.db" --grpc-addr 127.0.0.1:0 --http-addr 127.0.0.1:0 \
    --workers 1 >"$WORK/out" 2>"$WORK/log" &
  PID=$!
  GRPC=
  for _ in $(seq 1 600); do
    GRPC=$(sed -n 's/^swoop-server listening grpc=\([^ ]*\).*$/\1/p' "$WORK/out")
    [ -n "$GRPC" ] && break
    sleep 0.1
  done
  [ -n "$GRPC" ] || { cat "$WORK/log" >&2; exit 1; }
}

echo "== machine: $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg), $(date -u +%F)"
for d in $DISTRIBUTIONS; do
  for n in $SIZES; do
    "$LATENCY" "$n" "$d" "$LOOKUPS" |
      python3 -c 'import json,sys; r=json.load(sys.stdin); r["path"]="in-process"; print(json.dumps(r))' >>"$OUT/fig7.jsonl"
    "$CLI" library synth --maneuvers "$n" --distribution "$d" --seed 1 --out "$WORK/library.json" >/dev/null
    start
    "$CLI" library import --server "http://$GRPC" "$WORK/library.json" >/dev/null
    "$CLI" bench lookup --server "http://$GRPC" --states "$WORK/library.json" --shuffle --reach-eps 3 \
      --sequential "$SEQUENTIAL" --json |
      python3 -c 'import json,sys; r=json.load(sys.stdin); print(json.dumps({"path":"gRPC","distribution":sys.argv[1],
        "maneuvers":int(sys.argv[2]),"lookups":r["requests"],"errors":r["errors"],
        "latency_us":{k:(v*1000 if v is not None else None) for k,v in r["latency_ms"].items()}}))' "$d" "$n" \
      >>"$OUT/fig7.jsonl"
    stop
    tail -n 2 "$OUT/fig7.jsonl"
  done
done
python3 bench/fig7_plot.py "$OUT/fig7.jsonl" "$OUT/fig7.md" "$OUT/fig7.svg"
cat "$OUT/fig7.md"
