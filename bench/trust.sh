#!/usr/bin/env bash
# The trust issue's figures against the release server on loopback:
# shedding of a burst (REST with wrk, gRPC with h2load), an oversized body
# refused from its headers (time, RSS), and /healthz behind 1,000 idle
# connections at a cap of 200. Prints what BENCHMARKS.md records.
#
#   cargo build --release -p swoop-server -p swoop-client && bash bench/trust.sh
#
# The library is 2,000 synthetic `catalog` maneuvers (`swoop library synth`).
# Needs wrk, h2load (Debian: wrk, nghttp2-client), curl, python3.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=target/release/swoop-server
CLI=target/release/swoop
KEY=bench-operator-key-0123
WORK=$(mktemp -d -t swoop-trust-XXXXXX)
export SWOOP_KEY=$KEY LOOKUP_BODY=$WORK/lookup.json
PID=
stop() { if [ -n "$PID" ]; then kill -TERM "$PID" 2>/dev/null || true; wait "$PID" 2>/dev/null || true; PID=; fi; }
trap 'stop; rm -rf "$WORK"' EXIT

# start ARGS...: a server on ports 0 with a fresh database; sets HTTP, GRPC, PID.
start() {
  stop
  rm -f "$WORK"/swoop.db*
  SWOOP_API_KEYS="bench:operator:$KEY" "$BIN" --database "sqlite://$WORK/swoop.db" \
    --grpc-addr 127.0.0.1:0 --http-addr 127.0.0.1:0 --workers 1 "$@" >"$WORK/out" 2>"$WORK/log" &
  PID=$!
  for _ in $(seq 1 300); do
    HTTP=$(sed -n 's/^swoop-server listening .*http=\([^ ]*\).*$/\1/p' "$WORK/out")
    GRPC=$(sed -n 's/^swoop-server listening grpc=\([^ ]*\).*$/\1/p' "$WORK/out")
    [ -n "$HTTP" ] && break
    sleep 0.1
  done
  curl -fsS -H "Authorization: Bearer $KEY" -H 'Content-Type: application/json' \
    --data-binary @"$WORK/library.json" "http://$HTTP/v1/library/import" >/dev/null
}
rss_kib() { awk '/^VmRSS/ {print $2}' "/proc/$PID/status"; }
# count ROUTE: requests by status from /metrics for one route.
count() {
  curl -s "http://$HTTP/metrics" | grep "^swoop_requests_total{" | grep "route=\"$1\"" |
    sed 's/.*status="\([^"]*\)"} \(.*\)/\1 \2/' | sort | tr '\n' ' '
  echo
}

echo "== machine: $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg)"
"$CLI" library synth --maneuvers 2000 --distribution catalog --seed 0 --out "$WORK/library.json" >/dev/null
python3 - "$WORK" <<'PY'
import struct, sys
def varint(n):
    out = b''
    while True:
        b = n & 0x7f; n >>= 7
        if n: out += bytes([b | 0x80])
        else: return out + bytes([b])
dbl = lambda f, v: varint(f << 3 | 1) + struct.pack('<d', v)
ld = lambda f, b: varint(f << 3 | 2) + varint(len(b)) + b
shape = [[0, 0, 0], [0.5, 0, 0], [1, 0.2, 0], [1.2, 0.7, 0], [1.2, 1.2, 0.1]]
state = dbl(1, 2.5) + b''.join(ld(2, dbl(1, x) + dbl(2, y) + dbl(3, z)) for x, y, z in shape)
msg = ld(1, state)
open(sys.argv[1] + '/lookup.grpc', 'wb').write(b'\0' + struct.pack('>I', len(msg)) + msg)
open(sys.argv[1] + '/lookup.json', 'w').write('{"state": {"entry_speed_mps": 2.5, "shape_m": %s}}' % shape)
open(sys.argv[1] + '/big.json', 'w').write('{"state": {"entry_speed_mps": 1, "shape_m": [' + ','.join(['[0,0,0]'] * 1_300_000) + ']}}')
PY

echo "== REST burst: 2,000 connections for 10 s, --max-concurrent-requests 64"
start --max-concurrent-requests 64 --max-connections 4096
wrk -t2 -c2000 -d10s -s bench/lookup.lua "http://$HTTP/v1/lookup" | grep -v '^ *[0-9.]*%'
echo "statuses: $(count /v1/lookup)"
echo "after the burst: $(curl -s -o /dev/null -w '%{http_code} in %{time_total} s' \
  -H "Authorization: Bearer $KEY" -H 'Content-Type: application/json' --data-binary @"$LOOKUP_BODY" "http://$HTTP/v1/lookup")"

echo "== gRPC burst: 1,000 streams (100 connections x 10) for 100,000 lookups, --max-concurrent-requests 64"
h2load -n 100000 -c 100 -m 10 -t 2 -H 'content-type: application/grpc' -H 'te: trailers' \
  -H "authorization: Bearer $KEY" -d "$WORK/lookup.grpc" "http://$GRPC/swoop.v1.LibraryService/Lookup" |
  grep -E 'finished in|requests:|time for request|req/s'
echo "statuses: $(count /swoop.v1.LibraryService/Lookup)"

echo "== a 10 MB lookup body, four at once"
before=$(rss_kib)
curls=()
for i in 1 2 3 4; do
  curl -s -o /dev/null -w "%{http_code} in %{time_total} s\n" -H "Authorization: Bearer $KEY" \
    -H 'Content-Type: application/json' --data-binary @"$WORK/big.json" "http://$HTTP/v1/lookup" &
  curls+=($!)
done
wait "${curls[@]}"
echo "RSS $before KiB before, $(rss_kib) KiB after ($(stat -c %s "$WORK/big.json") bytes each)"

echo "== /healthz and gRPC health behind 1,000 idle connections, --max-connections 200"
start --max-connections 200 --idle-timeout-s 30
python3 - "$HTTP" "$GRPC" <<'PY'
import socket, subprocess, sys, time
http, grpc = sys.argv[1], sys.argv[2]
idle = []
for i in range(1000):
    host, port = (http if i % 2 == 0 else grpc).rsplit(':', 1)
    idle.append(socket.create_connection((host, int(port))))
t = time.monotonic()
out = subprocess.run(['curl', '-s', '-w', ' %{http_code}', f'http://{http}/healthz'], capture_output=True, text=True).stdout
print(f"/healthz with 1,000 idle connections open: {out.split()} in {time.monotonic() - t:.3f} s")
PY
echo "denied: $(curl -s "http://$HTTP/metrics" | grep '^swoop_requests_denied_total' | tr '\n' ' ')"
