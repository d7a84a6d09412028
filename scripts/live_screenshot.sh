#!/usr/bin/env bash
# The live view as a person sees it, from the app itself: runs the reproduction with
# --live, serves the Lichtblick web build (../shared/tools/lichtblick/web) with the
# project's layout, opens it in Debian's Chromium through puppeteer-core (screenshot.js),
# and saves screenshots and the page's text. Not a CI test: on two cores with software
# WebGL it takes minutes.
#
#   scripts/live_screenshot.sh OUT_DIR [LIVE_RATE_HZ] [LIVE_SPEED] [SHOTS] [END]
#
# OUT_DIR/shot-*.png, shot-console.log (with the page's text at each shot), run.log. With
# LAG=1, instead of screenshots, the app's clock is read every second (scripts/live_lag.js)
# and OUT_DIR/lag.txt says how far the app was behind the run (median and max, wall s).
# Needs: chromium (apt), puppeteer-core (npm, in $PPTR, default /tmp/pptr), a supple
# built with the live part (SUPPLE, default target/debug/supple), and the main job's model.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:?usage: scripts/live_screenshot.sh OUT_DIR [LIVE_RATE_HZ] [LIVE_SPEED] [SHOTS] [END]}
rate=${2:-60}
speed=${3:-0.25}
shots=${4:-20,40}
end=${5:-45}
supple=${SUPPLE:-target/debug/supple}
pptr=${PPTR:-/tmp/pptr}
tools=$(cd ../shared/tools/lichtblick && pwd)
model="$PWD/out/assembly/fit/model-wls-higham.ron"
[ -x "$supple" ] || { echo "no $supple: cargo build --features full" >&2; exit 2; }
[ -f "$model" ] || { echo "no $model: run the main job first" >&2; exit 2; }
[ -d "$pptr/node_modules/puppeteer-core" ] || { echo "no puppeteer-core in $pptr: (mkdir -p $pptr && cd $pptr && npm install puppeteer-core)" >&2; exit 2; }
command -v chromium >/dev/null || { echo "no chromium: apt-get install chromium" >&2; exit 2; }
mkdir -p "$out"
out=$(cd "$out" && pwd)

# the app and the layout, on loopback ports of their own
web=$(mktemp -d)
run_pid=""
trap 'kill $run_pid $http_pid 2>/dev/null || true; rm -rf "$web"' EXIT
cp -r "$tools/web/." "$web/"
cp foxglove/supple.json "$web/supple.json"
http_port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
ws_port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
python3 -m http.server "$http_port" --bind 127.0.0.1 --directory "$web" >/dev/null 2>&1 &
http_pid=$!

url="http://127.0.0.1:$http_port/?ds=foxglove-websocket&ds.url=ws%3A%2F%2F127.0.0.1%3A$ws_port&layoutUrl=http%3A%2F%2F127.0.0.1%3A$http_port%2Fsupple.json&openIn=web"
start_run() {
    "$supple" run pipelines/assembly/reproduce.ron --out "$out/run" --quiet \
        --set "policy.model=\"$model\"" --set "view.model=Some(\"$model\")" \
        --live "127.0.0.1:$ws_port" --live-rate "$rate" --live-speed "$speed" >"$out/run.log" 2>&1 &
    run_pid=$!
    t_run=$(date +%s.%N)
}
if [ -n "${LAG:-}" ]; then
    # the app's clock read every second (scripts/live_lag.js) instead of screenshots; the
    # page loads first (20 s here), so that the whole run is watched
    NODE_PATH="$pptr/node_modules" node scripts/live_lag.js "$url" 1 "$end" >"$out/lag-readings.txt" 2>"$out/lag.log" &
    lag_pid=$!
    sleep 20
    start_run
    wait "$lag_pid" || true
else
    start_run
    for _ in $(seq 100); do grep -q "live view on" "$out/run.log" && break; sleep 0.1; done
    (cd "$pptr" && NODE_PATH="$pptr/node_modules" node "$tools/screenshot.js" "$url" "$out/shot" "$shots" "$end") >"$out/screenshot.log" 2>&1 || true
fi
kill "$run_pid" 2>/dev/null || true
wait "$run_pid" 2>/dev/null || true
[ -n "${LAG:-}" ] || exit 0

# the lag: at each reading, the pipeline's time then (the paced Sim clock from the run's
# start) less the time the app showed, in wall seconds; while the run lasts
python3 - "$out" "$speed" "$rate" "$t_run" <<'EOF'
import json, statistics, sys
out, speed, rate, t_run = sys.argv[1], float(sys.argv[2]), sys.argv[3], float(sys.argv[4])
stats = json.load(open(f"{out}/run/stats.json"))
run_s, end_s = stats["wall_seconds"], stats["ticks"] / 1000.0
lags, last = [], None
for line in open(f"{out}/lag-readings.txt"):
    at, shown = line.split()
    at = float(at) - t_run
    if shown == "none" or at <= 0:
        continue
    last = float(shown)
    if at <= run_s + 2.0:  # while the run lasts, and the 2 s a viewer's close takes
        lags.append(min(at, run_s) * speed - last)  # pipeline seconds the app is behind
with open(f"{out}/lag.txt", "w") as f:
    f.write(f"live rate {rate} Hz, live speed {speed}, a {end_s:.2f} s run: ")
    if lags:
        f.write(f"{len(lags)} readings; the app behind the pipeline by median {statistics.median(lags):.2f} s, "
                f"max {max(lags):.2f} s; the last time it showed {last:.2f} s\n")
    else:
        f.write("no reading of the app's clock while it ran\n")
print(open(f"{out}/lag.txt").read(), end="")
EOF
