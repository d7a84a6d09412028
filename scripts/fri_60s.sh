#!/usr/bin/env bash
# The fri sink against `supple sim krc` for 60 s at 1 kHz on loopback: the sink's answer
# time (measurement received → command sent; stats.json, node "lwr") and the KRC's late
# and missed answers.
#
#   scripts/fri_60s.sh [path/to/supple] [seconds]
#
# STRATEGY=cartesian runs both sides in FRI's Cartesian impedance (the stiffness in its
# eigenbasis) instead of the paper's joint torques. REALTIME=N runs the sink's ticks under
# SCHED_FIFO at N and the KRC's cycle at N + 10 (root, CAP_SYS_NICE or an rtprio limit).
set -euo pipefail
SUPPLE=${1:-target/release/supple}
SECONDS_=${2:-60}
KRC=${KRC:-127.0.0.1:49937}
SINK=${SINK:-127.0.0.1:49938}
OUT=$(mktemp -d)
case "${STRATEGY:-joint}" in
    joint) SINK_STRATEGY=JointImpedance ;;
    cartesian) SINK_STRATEGY=CartesianImpedance ;;
    *) echo "STRATEGY=$STRATEGY: joint or cartesian" >&2; exit 2 ;;
esac
RT_KRC=() RT_SINK=()
if [ -n "${REALTIME:-}" ]; then RT_KRC=(--realtime $((REALTIME + 10))); RT_SINK=(--realtime "$REALTIME"); fi
"$SUPPLE" sim krc --bind "$KRC" --remote "$SINK" --payload urdf/table_payload.urdf --strategy "${STRATEGY:-joint}" "${RT_KRC[@]}" \
    --duration $((SECONDS_ + 10)) > "$OUT/krc.txt" &
SIM=$!
trap 'kill $SIM 2>/dev/null || true' EXIT
sleep 0.5
"$SUPPLE" run pipelines/fri_hold.ron --quiet --out "$OUT/run" --set "lwr.listen=\"$SINK\"" --set "lwr.strategy=$SINK_STRATEGY" "${RT_SINK[@]}" \
    --set "clock=Wall(rate_hz: 1000, duration_s: Some($SECONDS_.0), driven_by: Some(\"lwr\"))"
kill -INT $SIM; wait $SIM || true
python3 - "$OUT" <<'PY'
import json, sys
d = sys.argv[1]
s = json.load(open(f"{d}/run/stats.json"))
n = next(n for n in s["nodes"] if n["node"] == "lwr")
c = n["counters"]
print(f"sink: {c['answered']} answered ({c['command_cycles']} in command mode), {c['skipped']} skipped, {c['refused']} refused; "
      f"answer time p50 {c['answer_p50_ns']/1e3:.0f} µs, p99 {c['answer_p99_ns']/1e3:.0f} µs, max {c['answer_max_ns']/1e3:.1f} µs; "
      f"step p50 {n['exec']['p50_us']} µs, p99 {n['exec']['p99_us']} µs over {s['ticks']} ticks")
print("krc:", open(f"{d}/krc.txt").read().strip().splitlines()[-1])
PY
