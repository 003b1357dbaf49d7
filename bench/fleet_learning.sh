#!/usr/bin/env bash
# What a fleet's experience does to a library (RESULTS.md, "Fleet learning"):
# a course-trained maze library on a release server; a test fleet (seed 2, no
# reports) flies it; a learning fleet of FLIGHTS disturbed flights (seed 1)
# reports every turn a primitive flew; then the test fleet flies again. Prints
# which primitives' Q moved, whether the switch now chooses differently for
# the nominal entries, and the two test fleets' navigation times and crashes.
#
#   cargo build --release --workspace --locked --bins && bash bench/fleet_learning.sh
#
# FLIGHTS (50), VEHICLES (10) and TIME_SCALE (4) override.
set -euo pipefail
cd "$(dirname "$0")/.."
FLIGHTS=${FLIGHTS:-50}
VEHICLES=${VEHICLES:-10}
TIME_SCALE=${TIME_SCALE:-4}
WORK=$(mktemp -d -t swoop-fleet-learning-XXXXXX)
. bench/server.sh
trap 'stop; rm -rf "$WORK"' EXIT
URL=
fleet() { "$CLI" fleet --course maze --server "$URL" --vehicles "$VEHICLES" --time-scale "$TIME_SCALE" --json "$@" 2>"$WORK/fleet.err" || { cat "$WORK/fleet.err" >&2; exit 1; }; }
summary() {
  python3 - "$1" "$2" <<'PY'
import json, sys
r = json.load(open(sys.argv[2]))
t = r["navigation_time_s"]
print("== %s: %d flights, completed %d, crashed %d, navigation time mean %.3f s (min %.2f, max %.2f), %d turns by primitives, %d outcomes reported (%d counted), errors %s"
      % (sys.argv[1], r["flights"], r["completed"], r["crashed"], t["mean"], t["min"], t["max"], r["primitive_turns"],
         r["outcomes_reported"], r["outcomes_counted"], r["errors"] or "none"))
for v in r["per_vehicle"]:
    for c in v["crashes"]:
        print("   %s %s" % (v["vehicle"], c))
PY
}

machine
start fresh
URL="http://$GRPC"
"$CLI" train --course maze --server "$URL" --json >"$WORK/train.json"
"$CLI" library export --server "$URL" "$WORK/before.json"
"$CLI" fly --course maze --controller agent --server "$URL" --json >"$WORK/nominal-before.json"
fleet --seed 2 --flights-per-vehicle $((FLIGHTS / VEHICLES)) >"$WORK/test-before.json"
summary "test fleet (seed 2) on the trained library" "$WORK/test-before.json"
fleet --seed 1 --flights-per-vehicle $((FLIGHTS / VEHICLES)) --report-outcomes >"$WORK/learn.json"
summary "learning fleet (seed 1, reporting)" "$WORK/learn.json"
"$CLI" library export --server "$URL" "$WORK/after.json"
"$CLI" fly --course maze --controller agent --server "$URL" --json >"$WORK/nominal-after.json"
fleet --seed 2 --flights-per-vehicle $((FLIGHTS / VEHICLES)) >"$WORK/test-after.json"
summary "test fleet (seed 2) after the learning fleet" "$WORK/test-after.json"
python3 - "$WORK" <<'PY'
import json, sys, collections
w = sys.argv[1]
before, after = (json.load(open(f"{w}/{n}.json")) for n in ("before", "after"))
learn = json.load(open(f"{w}/learn.json"))
moved = []
for mb, ma in zip(before["maneuvers"], after["maneuvers"]):
    for j, (ab, aa) in enumerate(zip(mb["actions"], ma["actions"])):
        if ab["visits"] != aa["visits"]:
            moved.append((mb["label"], j, ab["q"], aa["q"], ab["visits"], aa["visits"]))
visits_added = sum(a[5] - a[4] for a in moved)
print("== %d actions' Q moved; visits added %d (outcomes counted %d)" % (len(moved), visits_added, learn["outcomes_counted"]))
rewards = collections.defaultdict(list)
for o in learn["outcomes"]:
    rewards[o["primitive_id"]].append(o["reward"])
print("   maneuver | action | Q before -> after | visits before -> after")
for label, j, qb, qa, vb, va in sorted(moved, key=lambda m: m[3] - m[2]):
    print("   %s | %d | %.2f -> %.2f | %d -> %d" % (label, j, qb, qa, vb, va))
crashed = sum(1 for o in learn["outcomes"] if o["measure"]["crashed"])
print("== outcomes: %d, of which crashed %d; reward mean %.2f" % (len(learn["outcomes"]), crashed,
      sum(o["reward"] for o in learn["outcomes"]) / max(1, len(learn["outcomes"]))))
nb, na = (json.load(open(f"{w}/nominal-{n}.json")) for n in ("before", "after"))
def choice(t):
    d = t.get("decision") or {}
    return (t["authority"], d.get("maneuver_label"), (d.get("primitive") or {}).get("duration_s"))
def q(t):
    d = t.get("decision") or {}
    return None if d.get("q") is None else round(d["q"], 2)
changed = [(t["index"], choice(a), q(a), choice(t), q(t)) for t, a in zip(na["turns"], nb["turns"]) if choice(t) != choice(a)]
lost = sum(1 for _, b, _, a, _ in changed if b[0] == "primitive" and a[0] != "primitive")
gained = sum(1 for _, b, _, a, _ in changed if b[0] != "primitive" and a[0] == "primitive")
print("== nominal flight: %.3f s before, %.3f s after; another primitive or controller at %d of %d turns (%d turns back to the baseline, %d gained a primitive)"
      % (nb["navigation_time_s"], na["navigation_time_s"], len(changed), len(na["turns"]), lost, gained))
for k, b, qb, a, qa in changed:
    print("   turn %d: %s %s (Q %s) -> %s %s (Q %s)" % (k, b[0], b[1], qb, a[0], a[1], qa))
PY
