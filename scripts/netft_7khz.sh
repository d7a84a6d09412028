#!/usr/bin/env bash
# A 7 kHz RDT stream for 60 s through the netft source: `supple sim netft` in one process,
# pipelines/sensors/netft_stream.ron in another, on loopback; prints the source's counts
# (records taken, lost by sequence) and the simulator's (records sent).
#
#   scripts/netft_7khz.sh [path/to/supple] [seconds]
set -euo pipefail
SUPPLE=${1:-target/release/supple}
SECONDS_=${2:-60}
PORT=${PORT:-49152}
OUT=$(mktemp -d)
"$SUPPLE" sim netft --listen "127.0.0.1:$PORT" --rate 7000 --duration $((SECONDS_ + 10)) > "$OUT/sim.txt" &
SIM=$!
trap 'kill $SIM 2>/dev/null || true' EXIT
sleep 0.5
"$SUPPLE" run pipelines/sensors/netft_stream.ron --quiet --out "$OUT/run" \
    --set "clock=Wall(rate_hz: 1000, duration_s: Some($SECONDS_.0))" --set "ft.sensor=\"127.0.0.1:$PORT\""
kill -INT $SIM; wait $SIM || true
python3 - "$OUT" <<'PY'
import json, sys
d = sys.argv[1]
s = json.load(open(f"{d}/run/stats.json"))
ft = next(n for n in s["nodes"] if n["node"] == "ft")
c = ft["counters"]
print(f"source: {c['records']} records in {c['datagrams']} datagrams, {c['lost']} lost by sequence, "
      f"{c['out_of_order']} out of order, {c['malformed']} refused; step p50 {ft['exec']['p50_us']} µs, "
      f"p99 {ft['exec']['p99_us']} µs, max {ft['exec']['max_us']} µs over {s['ticks']} ticks")
print("simulator:", open(f"{d}/sim.txt").read().strip().splitlines()[-1])
PY
