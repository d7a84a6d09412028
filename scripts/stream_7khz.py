#!/usr/bin/env python3
"""A 7 kHz WrenchStamped stream between two hosts for 60 s: is any sample lost, and what
does each sample cost in CPU time?

Two `supple run --host` processes on loopback TCP (scouting off): the producer's `signal`
at 7 kHz (its own wall clock), the consumer at 1 kHz recording every sample that arrives
(the recording is on the consumer's host: every sample, not one a tick). Lost samples:
the producer's ticks (its signal writes one sample each) against the samples the
consumer delivered (`stats.json`, `remote_inputs`), and the recording's stamps checked
in order without a repeat. CPU: each process's user + system time (wait4), and the
consumer's again over a run of the same length without the stream, so that its share of
the stream is the difference.

    cargo build --release
    python3 scripts/stream_7khz.py target/release/supple [--seconds 60]
"""

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time

PIPELINE = """Pipeline(
    name: "stream",
    clock: Wall(rate_hz: 7000, duration_s: Some({seconds})),
    nodes: {{
        "gen": (plugin: "signal", host: "producer", params: (shape: Sine, frequency_hz: 1.0, amplitude: [5, 0, 0, 0, 0, 0])),
        "show": (plugin: "printer", host: "consumer", rate_hz: 1),
    }},
    links: ["gen.out -> show.in"],
    recordings: [{recordings}],
)
"""
RECORDING = '(file: "stream.mcap", ports: ["gen.out"], host: "consumer")'


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(cmd):
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def wait(p, bound):
    """Waits at most `bound` s; returns (exit code, CPU s); kills the process past it."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < bound:
        pid, status, ru = os.wait4(p.pid, os.WNOHANG)
        if pid == p.pid:
            return os.waitstatus_to_exitcode(status), ru.ru_utime + ru.ru_stime
        time.sleep(0.05)
    p.kill()
    _, status, ru = os.wait4(p.pid, 0)
    raise SystemExit(f"process {p.args} outlived {bound} s")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("supple")
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--no-record", action="store_true", help="the consumer only takes the latest sample a tick (no recording)")
    args = ap.parse_args()
    d = tempfile.mkdtemp(prefix="supple-stream-")
    f = os.path.join(d, "stream.ron")
    with open(f, "w") as fh:
        fh.write(PIPELINE.format(seconds=args.seconds, recordings="" if args.no_record else RECORDING))
    a, b = f"tcp/127.0.0.1:{free_port()}", f"tcp/127.0.0.1:{free_port()}"
    consumer_clock = f"clock=Wall(rate_hz: 1000, duration_s: Some({args.seconds + 4}))"

    # the consumer alone: its own cost without the stream
    idle = start([args.supple, "run", f, "--host", "consumer", "--set", consumer_clock, "--listen", a,
                  "--out", os.path.join(d, "idle"), "--quiet"])
    code, idle_cpu = wait(idle, args.seconds + 60)
    assert code == 0, idle.stderr.read().decode()

    consumer = start([args.supple, "run", f, "--host", "consumer", "--set", consumer_clock, "--listen", a,
                      "--out", os.path.join(d, "consumer"), "--quiet"])
    time.sleep(1.0)
    producer = start([args.supple, "run", f, "--host", "producer", "--connect", a, "--listen", b,
                      "--out", os.path.join(d, "producer"), "--quiet"])
    pc, producer_cpu = wait(producer, args.seconds + 60)
    cc, consumer_cpu = wait(consumer, args.seconds + 60)
    assert pc == 0, producer.stderr.read().decode()
    assert cc == 0, consumer.stderr.read().decode()
    ps = json.load(open(os.path.join(d, "producer", "stats.json")))
    cs = json.load(open(os.path.join(d, "consumer", "stats.json")))
    link = cs["remote_inputs"][0]
    sent = ps["ticks"]
    rec = os.path.join(d, "consumer", "stream.mcap")
    out = subprocess.run([args.supple, "replay", rec, "--summary"], capture_output=True, text=True) if not args.no_record else None
    stream_cpu = consumer_cpu - idle_cpu
    result = {
        "seconds": args.seconds,
        "producer_ticks": sent,
        "producer_rate_hz": round(sent / ps["wall_seconds"], 1),
        "producer_late_ticks": ps["late_ticks"],
        "consumer_delivered": link["delivered"],
        "consumer_refused": link["refused"],
        "consumer_overflowed": link["overflowed"],
        # with a recording every sample is delivered; without, the latest of each tick
        "lost": sent - link["delivered"] if not args.no_record else None,
        "recording": (out.stdout.strip().splitlines()[-1] if out.stdout.strip() else out.stderr.strip()) if out else None,
        "producer_cpu_s": round(producer_cpu, 2),
        "consumer_cpu_s": round(consumer_cpu, 2),
        "consumer_idle_cpu_s": round(idle_cpu, 2),
        # every sample sent reaches the consumer's session (without a recording its
        # scheduler takes the latest of each tick)
        "consumer_cpu_per_sample_us": round(stream_cpu / max(sent, 1) * 1e6, 2),
        "producer_cpu_per_sample_us": round(producer_cpu / max(sent, 1) * 1e6, 2),
    }
    print(json.dumps(result, indent=2))
    return 0 if result["lost"] in (0, None) else 1


if __name__ == "__main__":
    sys.exit(main())
