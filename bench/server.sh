# Sourced by the bench scripts: start and stop the release server on ports 0
# with a database in $WORK. Sets HTTP, GRPC and PID.
BIN=${BIN:-target/release/swoop-server}
CLI=${CLI:-target/release/swoop}
PID=
stop() { if [ -n "$PID" ]; then kill -TERM "$PID" 2>/dev/null || true; wait "$PID" 2>/dev/null || true; PID=; fi; }

# start [fresh] [server args…]: a server on ports 0 (a fresh database with `fresh`).
start() {
  stop
  if [ "${1:-}" = fresh ]; then rm -f "$WORK"/swoop.db*; shift; fi
  : >"$WORK/out"
  "$BIN" --database "sqlite://$WORK/swoop.db" --grpc-addr 127.0.0.1:0 --http-addr 127.0.0.1:0 "$@" \
    >"$WORK/out" 2>"$WORK/log" &
  PID=$!
  HTTP=
  for _ in $(seq 1 3000); do
    HTTP=$(sed -n 's/^swoop-server listening .*http=\([^ ]*\).*$/\1/p' "$WORK/out")
    GRPC=$(sed -n 's/^swoop-server listening grpc=\([^ ]*\).*$/\1/p' "$WORK/out")
    [ -n "$HTTP" ] && break
    sleep 0.05
  done
  [ -n "$HTTP" ] || { cat "$WORK/log" >&2; exit 1; }
}
machine() { echo "== machine: $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg), $(date -u '+%F %H:%M') UTC, commit $(git rev-parse --short HEAD)"; }
