#!/usr/bin/env bash
# A whole rehearsed session of the lab's plan (pipelines/lab.ron: 16 demonstrations),
# driven in a terminal under tmux as a person would: space to start each demonstration,
# the scene's end, k to keep; then the fit, the reproductions and the report. Prints the
# session's wall time and where its report is (BENCHMARKS.md, "The lab's session").
#
#   scripts/rehearse_session.sh [OUT] [SUPPLE]     (default out/lab-rehearsal, target/release/supple)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/lab-rehearsal}
bin=${2:-target/release/supple}
sock=$(mktemp -u /tmp/supple-rehearse.XXXXXX)
code=$(mktemp -u /tmp/supple-rehearse-code.XXXXXX)
trap 'tmux -S "$sock" kill-server 2>/dev/null || true' EXIT
rm -rf "$out"
screen() { tmux -S "$sock" capture-pane -p -t s; }
wait_for() { # text, bound in s
    local t0=$SECONDS
    until screen | grep -qF -- "$1"; do
        if (( SECONDS - t0 > $2 )); then echo "no '$1' within $2 s:"; screen; exit 1; fi
        sleep 0.2
    done
}
t0=$(date +%s.%N)
tmux -S "$sock" new-session -d -s s -x 110 -y 34 "$bin teach pipelines/lab.ron --out $out --rehearse; echo \$? > $code; sleep 900"
for i in $(seq 1 16); do
    wait_for "$i of 16:" 60
    wait_for "space: start recording" 60
    tmux -S "$sock" send-keys -t s Space
    # SUPPLE_SCREEN=FILE keeps the 5th demonstration's live screen, with its colours
    if [ "$i" = 5 ] && [ -n "${SUPPLE_SCREEN:-}" ]; then
        sleep 6
        tmux -S "$sock" capture-pane -e -p -t s > "$SUPPLE_SCREEN"
    fi
    wait_for "k: keep" 120
    tmux -S "$sock" send-keys -t s k
done
until [ -s "$code" ]; do sleep 0.5; done
t1=$(date +%s.%N)
screen | grep -v '^$' | tail -8
echo "exit $(cat "$code"); the session took $(echo "$t1 - $t0" | bc) s"
