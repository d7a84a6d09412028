#!/usr/bin/env bash
# The reproduction's three hosts (pipelines/distributed/reproduce.ron) on a lossy network:
# packets dropped at random by iptables (`-m statistic --mode random`) inside network
# namespaces this script makes and deletes. Prints, for each run, the age of the commands
# when they reached the robot host (its recording's log time minus each command's stamp)
# and how often the arm fell to its safe spring (lwr's `commands_lost` in stats.json).
#
#   scripts/lossy_network.sh LOSS SCOPE [RUNS]
#     LOSS   the share of packets dropped, e.g. 0.01
#     SCOPE  all:     the three hosts in one namespace, loss on every host's port
#            sensing: the sensing host in a namespace of its own, loss on its link only
#     RUNS   runs in a row (default 1)
#   SUPPLE=path/to/supple (default target/debug/supple, built with `distributed`)
#   MODEL=path/to/model.ron (default the main job's, out/assembly/fit/model-wls-higham.ron)
#
# Needs root, iptables (Debian's package) and Python's `mcap` (pip). BENCHMARKS.md, issue 29.
set -euo pipefail
loss=${1:?loss, e.g. 0.01}
scope=${2:?scope: all or sensing}
runs=${3:-1}
cd "$(dirname "$0")/.."
B=${SUPPLE:-target/debug/supple}
M=$(realpath "${MODEL:-out/assembly/fit/model-wls-higham.ron}")
F=pipelines/distributed/reproduce.ron
[ -x "$B" ] && [ -f "$M" ] || { echo "need $B (cargo build --features distributed) and $M (the main job)"; exit 2; }

ages() {
    python3 - "$1" <<'EOF'
import struct, sys
from mcap.reader import make_reader
ages = []
with open(sys.argv[1], "rb") as f:
    for _, _, m in make_reader(f).iter_messages(topics=["/policy/cmd"]):
        sec, nsec = struct.unpack_from("<iI", m.data, 4)  # header stamp, after the CDR header
        ages.append(m.log_time * 1e-9 - (sec + nsec * 1e-9))
ages.sort()
q = lambda p: ages[min(len(ages) - 1, int(p * len(ages)))] * 1e3
print(f"{len(ages)} commands, age p50 {q(0.5):.2f} ms, p99 {q(0.99):.2f} ms, max {ages[-1] * 1e3:.1f} ms", end="")
EOF
}

one_run() {
    local out=$1 id=$$ pids=()
    local ctl=supple_lc$id sense=supple_ls$id
    ip netns add "$ctl"
    ip -n "$ctl" link set lo up
    local net_robot=() net_control=() net_sensing=() sensing_ns=$ctl
    if [ "$scope" = all ]; then
        for p in 7461 7462 7463; do
            for proto in tcp udp; do
                for dir in --dport --sport; do
                    ip netns exec "$ctl" iptables -A INPUT -p $proto $dir $p -m statistic --mode random --probability "$loss" -j DROP
                done
            done
        done
    else
        ip netns add "$sense"
        ip -n "$sense" link set lo up
        ip link add sla$id type veth peer name slb$id
        ip link set sla$id netns "$ctl"
        ip link set slb$id netns "$sense"
        ip -n "$ctl" addr add 10.232.0.1/24 dev sla$id
        ip -n "$sense" addr add 10.232.0.2/24 dev slb$id
        ip -n "$ctl" link set sla$id up
        ip -n "$sense" link set slb$id up
        for chain in "INPUT -i" "OUTPUT -o"; do
            # shellcheck disable=SC2086
            ip netns exec "$sense" iptables -A $chain slb$id -m statistic --mode random --probability "$loss" -j DROP
        done
        net_robot=(--listen tcp/10.232.0.1:7461)
        net_control=(--listen tcp/10.232.0.1:7462 --connect tcp/10.232.0.1:7461)
        net_sensing=(--listen tcp/10.232.0.2:7463 --connect tcp/10.232.0.1:7461 --connect tcp/10.232.0.1:7462)
        sensing_ns=$sense
    fi
    mkdir -p "$out"
    host() { # ns name flags...
        local ns=$1 name=$2
        shift 2
        ip netns exec "$ns" "$B" run $F --host "$name" --set "policy.model=\"$M\"" --out "$out/$name" --quiet -v "$@" 2>"$out/$name.log" &
        pids+=($!)
    }
    host "$ctl" robot "${net_robot[@]}"
    host "$ctl" control "${net_control[@]}"
    host "$sensing_ns" sensing "${net_sensing[@]}"
    wait "${pids[2]}" || true
    # the robot first, so that its end is not read as the control host's silence
    kill -INT "${pids[0]}"; wait "${pids[0]}" || true
    kill -INT "${pids[1]}"; wait "${pids[1]}" || true
    local dropped
    dropped=$(for ns in $(printf '%s\n' "$ctl" "$sensing_ns" | uniq); do ip netns exec "$ns" iptables -L -v -n -x; done | awk '$3 == "DROP" {d += $1} END {print d + 0}')
    ip netns delete "$ctl"
    [ "$sensing_ns" != "$ctl" ] && ip netns delete "$sensing_ns"
    # the peers each host reached on a UDP twin (2 each: else best effort rode on TCP)
    local udp=""
    for h in robot control sensing; do
        udp+=" $h $(grep -o 'link to [0-9a-f]* over udp/[^:]*:[0-9]*: up' "$out/$h.log" | sort -u | wc -l)"
    done
    echo "loss $loss on $scope: $(ages "$out/robot/reproduction.mcap"); UDP twins up:$udp; falls to the safe spring $(python3 -c "import json,sys; print(next(n['counters']['commands_lost'] for n in json.load(open(sys.argv[1]))['nodes'] if n['node']=='lwr'))" "$out/robot/stats.json"); $dropped packets dropped"
}

for i in $(seq 1 "$runs"); do
    one_run "$(mktemp -d /tmp/supple-loss.XXXXXX)"
done
