#!/usr/bin/env bash
# The main job over seeds 1-7 (pipelines/assembly.ron with `seed:` changed, in a copy of
# pipelines/), then each estimator's errors against the teacher's truth and its
# stiff-to-compliant ratio, seed by seed: README "What the main job shows" and BENCHMARKS
# "Every stiffness within 10 % of the truth".
#
#   cargo build --release && scripts/estimators_over_seeds.sh [OUT] [SEEDS...]
#
# With LEVEL=1 the arm holds the table level (lwr-sim's q0 swept in both the demonstrations
# and the reproductions: the same tool position, its frame the base's), README "The scene".
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/seeds}
shift || true
seeds=${*:-1 2 3 4 5 6 7}
copy=$(mktemp -d)
trap 'rm -rf "$copy"' EXIT
cp -r pipelines urdf "$copy/"
for s in $seeds; do
  sed "s/^    seed: 1,/    seed: $s,/" pipelines/assembly.ron > "$copy/pipelines/assembly.ron"
  if [ "${LEVEL:-0}" = 1 ]; then
    sed -i 's/^            sweep: \[$/            sweep: [ ("lwr.q0", ["[0.0, 1.0593, 0.0, -0.6842, 0.0, -1.7435, 0.0]"]),/' "$copy/pipelines/assembly.ron"
  fi
  target/release/supple run "$copy/pipelines/assembly.ron" --out "$out/seed$s" --quiet
done
python3 - "$out" $seeds <<'PY'
import json, sys
out, seeds = sys.argv[1], sys.argv[2:]
pct = lambda v: f"{min(v)*100:.1f}-{max(v)*100:.1f} %"
print("| seed | estimator | against the truth: stiff / compliant | against the steady truth: stiff / compliant | ratio (teacher's / steady teacher's) |")
print("|---|---|---|---|---|")
for s in seeds:
    r = json.load(open(f"{out}/seed{s}/report.json"))
    for name in ["wls-higham", "sdp", "impedance"]:
        e = r["estimators"][name]; c = e["compliant_component"]
        split = lambda k: ([x for i, x in enumerate(e[k]) if i != c], e[k][c])
        (st, co), (sst, sco) = split("relative_error"), split("relative_error_steady")
        ratio = lambda t: sum(x for i, x in enumerate(t) if i != c) / (len(t) - 1) / t[c]
        print(f"| {s} | {name} | {pct(st)} / {co*100:.1f} % | {pct(sst)} / {sco*100:.1f} % | {e['stiff_to_compliant_ratio']:.2f} ({ratio(e['truth_trace']):.2f} / {ratio(e['truth_trace_steady']):.2f}) |")
print()
print("| seed | stiff components for the four legs | legs: stiffness screwing / moving | centre, upside down | deflection while screwing |")
print("|---|---|---|---|---|")
for s in seeds:
    r = json.load(open(f"{out}/seed{s}/report.json"))
    legs = [t for t in r["reproductions"] if t["situation"].startswith("Leg")]
    other = [t for t in r["reproductions"] if not t["situation"].startswith("Leg")]
    comps = {d["stiff_component"] for d in r["demonstrations"]}
    rat = [t["screwing_to_moving_ratio"] for t in legs]
    dfl = [t["deflection_screwing_mm"] for t in legs]
    print(f"| {s} | {len(comps)} | {min(rat):.1f}-{max(rat):.1f}× | {', '.join(format(t['screwing_to_moving_ratio'], '.2f') + '×' for t in other)} | {min(dfl):.1f}-{max(dfl):.1f} mm |")
PY
