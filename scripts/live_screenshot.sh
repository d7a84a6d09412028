#!/usr/bin/env bash
# The live view as a person sees it, from the app itself: runs the reproduction with
# --live, serves the Lichtblick web build (../shared/tools/lichtblick/web) with the
# project's layout, opens it in Debian's Chromium through puppeteer-core (screenshot.js),
# and saves screenshots and the page's text. Not a CI test: on two cores with software
# WebGL it takes minutes.
#
#   scripts/live_screenshot.sh OUT_DIR [LIVE_RATE_HZ] [LIVE_SPEED] [SHOTS] [END]
#
# OUT_DIR/shot-*.png, shot-console.log (with the page's text at each shot), run.log, and
# lag.txt: at each shot, the pipeline's time then (from the run's start, paced to
# LIVE_SPEED) beside the newest /policy/cmd stamp the app's Raw Messages panel shows.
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
trap 'kill $run_pid $http_pid 2>/dev/null || true; rm -rf "$web"' EXIT
cp -r "$tools/web/." "$web/"
cp foxglove/supple.json "$web/supple.json"
http_port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
ws_port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
python3 -m http.server "$http_port" --bind 127.0.0.1 --directory "$web" >/dev/null 2>&1 &
http_pid=$!

# the run: long enough for the shots (the scene's episode, paced to LIVE_SPEED)
"$supple" run pipelines/assembly/reproduce.ron --out "$out/run" --quiet \
    --set "policy.model=\"$model\"" --set "view.model=Some(\"$model\")" \
    --live "127.0.0.1:$ws_port" --live-rate "$rate" --live-speed "$speed" >"$out/run.log" 2>&1 &
run_pid=$!
t_run=$(date +%s.%N)
for _ in $(seq 100); do grep -q "live view on" "$out/run.log" && break; sleep 0.1; done

url="http://127.0.0.1:$http_port/?ds=foxglove-websocket&ds.url=ws%3A%2F%2F127.0.0.1%3A$ws_port&layoutUrl=http%3A%2F%2F127.0.0.1%3A$http_port%2Fsupple.json&openIn=web"
t_page=$(date +%s.%N)
(cd "$pptr" && node "$tools/screenshot.js" "$url" "$out/shot" "$shots" "$end") >"$out/screenshot.log" 2>&1 || true
kill "$run_pid" 2>/dev/null || true
wait "$run_pid" 2>/dev/null || true

# the lag: screenshot.js logs each shot's seconds after the page's load and the page's text
python3 - "$out" "$t_run" "$t_page" "$speed" "$rate" <<'EOF'
import re, sys
out, t_run, t_page, speed, rate = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4]), sys.argv[5]
log = open(f"{out}/shot-console.log", encoding="utf-8", errors="replace").read()
rows = []
for m in re.finditer(r"--- start shot t=(\S+) at ([\d.]+)s\n(?:.*\n)*?body text: (.*)\n", log):
    at = t_page + float(m.group(2)) - t_run          # wall seconds since the run started
    pipeline = at * speed                             # the paced Sim clock's time then
    text = m.group(3)
    # the Raw Messages panel of /policy/cmd: its header's stamp, sec and nanosec
    s = re.search(r"sec\D{0,12}?(\d+)\D{1,40}?nanosec\D{0,12}?(\d+)", text)
    shown = int(s.group(1)) + int(s.group(2)) * 1e-9 if s else None
    lag = (pipeline - shown) / speed if shown is not None else None
    rows.append((m.group(1), pipeline, shown, lag))
with open(f"{out}/lag.txt", "w") as f:
    f.write(f"live rate {rate} Hz, live speed {speed}\n")
    for shot, pipeline, shown, lag in rows:
        f.write(f"shot {shot}s: pipeline time {pipeline:.2f} s, the panel's newest /policy/cmd {shown if shown is None else f'{shown:.2f}'} s, "
                f"lag {'unread' if lag is None else f'{lag:.1f} s of wall time'}\n")
print(open(f"{out}/lag.txt").read(), end="")
EOF
