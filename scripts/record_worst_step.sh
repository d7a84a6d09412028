#!/usr/bin/env bash
# The worst control-step times of a 1 kHz wall-clock pipeline recording every port: the
# assembly reproduction (Leg(2), 8 s) with all of its outputs recorded to MCAP, run with
# each supple binary given, one after the other, REPEAT times each, interleaved. Prints,
# per run, the tick-level figures the runtime itself measured (stats.json): p50, p99 and
# max of the recorder's step, the sum of every node's p99, overruns and late ticks.
#
#   scripts/record_worst_step.sh MODEL.ron NAME=BINARY [NAME=BINARY ...]
# (REPEAT=3 by default; the model: out/assembly/fit/model-wls-higham.ron of the main job)
set -euo pipefail
model=$(realpath "$1"); shift
repeat=${REPEAT:-3}
work=$(mktemp -d)
here=$(cd "$(dirname "$0")/.." && pwd)
sed -e 's|clock: Sim(rate_hz: 1000, duration_s: None, seed: 200)|clock: Wall(rate_hz: 1000, duration_s: None)|' \
    -e "s|model: \"model.ron\"|model: \"$model\"|" \
    -e 's|situation: Leg(0)|situation: Leg(2)|' \
    -e 's|recordings: \[.*\]|recordings: [(file: "all.mcap", ports: ["lwr.joints", "lwr.tool", "lwr.wrench", "lwr.truth", "scene.partner", "scene.teacher", "scene.leg", "scene.truth", "load.spring", "policy.cmd"])]|' \
    "$here/pipelines/assembly/reproduce.ron" > "$here/pipelines/assembly/.wall_all.ron"
trap 'rm -f "$here/pipelines/assembly/.wall_all.ron"; rm -rf "$work"' EXIT
grep -q 'Wall(' "$here/pipelines/assembly/.wall_all.ron"
printf '%-10s %4s %10s %10s %10s %12s %9s %6s %9s  %s\n' binary run "rec p50" "rec p99" "rec max" "sum of p99" overruns late dropped "overruns by node"
for r in $(seq 1 "$repeat"); do
  for pair in "$@"; do
    name=${pair%%=*}; bin=${pair#*=}
    out="$work/$name-$r"
    "$bin" run "$here/pipelines/assembly/.wall_all.ron" --out "$out" --quiet > /dev/null
    python3 - "$out/stats.json" "$name" "$r" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
rec = [n for n in s["nodes"] if n["plugin"] == "record"][0]
p99 = sum(n["exec"]["p99_us"] for n in s["nodes"])
over = sum(n["overruns"] for n in s["nodes"])
by = ", ".join("%s %d" % (n["node"], n["overruns"]) for n in s["nodes"] if n["overruns"])
print("%-10s %4s %8.2fµs %8.2fµs %8.1fµs %10.1fµs %9d %6d %9s  %s" % (sys.argv[2], sys.argv[3], rec["exec"]["p50_us"], rec["exec"]["p99_us"],
      rec["exec"]["max_us"], p99, over, s["late_ticks"], rec.get("counters", {}).get("dropped", "-"), by))
PY
  done
done
