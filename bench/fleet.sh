#!/usr/bin/env bash
# The fleet issue's benchmark: VEHICLES (100) vehicles flying the maze in real
# time against a local release server with a course-trained library, each
# asking the server half a second before each turn. Prints the fleet report
# (overruns, deadline misses, lookup latency, CPU) that BENCHMARKS.md records.
#
#   cargo build --release --workspace --locked --bins && bash bench/fleet.sh
#
# VEHICLES, TIME_SCALE (1) and FLEET_ARGS (extra `swoop fleet` flags) override.
set -euo pipefail
cd "$(dirname "$0")/.."
VEHICLES=${VEHICLES:-100}
TIME_SCALE=${TIME_SCALE:-1}
WORK=$(mktemp -d -t swoop-fleet-XXXXXX)
. bench/server.sh
trap 'stop; rm -rf "$WORK"' EXIT

machine
start fresh
"$CLI" train --course maze --server "http://$GRPC" --json >"$WORK/train.json"
python3 -c 'import json, sys; j = json.load(open(sys.argv[1])); print("== trained on the server: %s maneuvers, %s primitives in %.1f s" % (j["maneuvers"], j["primitives"], j["wall_time_s"]))' "$WORK/train.json"
# CPU time the hypervisor gave to others during the run (the steal column of /proc/stat).
steal_s() { awk '/^cpu / {printf "%.1f", $9 / 100}' /proc/stat; }
STEAL0=$(steal_s)
# shellcheck disable=SC2086
"$CLI" fleet --vehicles "$VEHICLES" --course maze --server "http://$GRPC" --time-scale "$TIME_SCALE" \
  --seed 1 ${FLEET_ARGS:-} --json --plot "$WORK" >"$WORK/fleet.json" 2>"$WORK/fleet.err" || { cat "$WORK/fleet.err" >&2; exit 1; }
python3 - "$WORK/fleet.json" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
l = r["lookup_latency_ms"]
print("== %d vehicles, %d flights: completed %d, crashed %d; navigation time mean %.2f s (min %.2f, max %.2f); %d turns by primitives"
      % (r["vehicles"], r["flights"], r["completed"], r["crashed"], r["navigation_time_s"]["mean"],
         r["navigation_time_s"]["min"], r["navigation_time_s"]["max"], r["primitive_turns"]))
print("== cycles %d, overruns %d, deadline misses %d (decisions late %d), lookups %d, latency p50 %s / p90 %s / p99 %s / max %s ms, errors %s"
      % (r["cycles"], r["cycle_overruns"], r["deadline_misses"], r["late_decisions"], r["lookups"],
         l["p50"], l["p90"], l["p99"], l["max"], r["errors"] or "none"))
print("== entries off the prediction p50 %s m / %s m/s, p99 %s m / %s m/s, max %s m / %s m/s, %d refused"
      % (r["entry_error_m"]["p50"], r["entry_error_mps"]["p50"], r["entry_error_m"]["p99"], r["entry_error_mps"]["p99"],
         r["entry_error_m"]["max"], r["entry_error_mps"]["max"], r["off_prediction"]))
c, w = r["decision_cpu_ms"], r["decision_wall_ms"]
print("== a turn's decision on its worker: CPU p50 %s / p99 %s / max %s ms, wall p50 %s / p99 %s / max %s ms"
      % (c["p50"], c["p99"], c["max"], w["p50"], w["p99"], w["max"]))
print("== client CPU %.1f s over %.1f s wall (%.2f cores)" % (r["cpu_s"], r["wall_s"], r["cpu_s"] / r["wall_s"]))
PY
echo "== stolen from this VM during the fleet: $(python3 -c "print(f'{$(steal_s) - $STEAL0:.1f}')") CPU s"
echo "== server CPU $(awk '{printf "%.1f s", ($14 + $15) / 100}' "/proc/$PID/stat")"
