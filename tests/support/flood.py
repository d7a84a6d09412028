#!/usr/bin/env python3
"""A misbehaving Zenoh peer for the flood test (tests/distributed.rs): it publishes bad
payloads on one key at a set rate, from its own process (Zenoh's release build, under
Python), as a peer on a lab's network would.

Of every 5,000 payloads one is oversized (2 MiB), one in ten holds a NaN (the CDR file
given), the rest are garbage (the file given). Each carries supple's wire format's
encoding and a sequence number attachment (u64 little-endian), so that only the payload
is wrong. Prints one JSON line: {"sent": N, "seconds": S}.

    python3 tests/support/flood.py --connect tcp/127.0.0.1:7461 --key supple/p/policy/cmd \\
        --type supple_msgs/msg/Impedance --nan nan.cdr --garbage garbage.bin --rate 100000 --duration 3
"""

import argparse
import json
import sys
import time

import zenoh


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--connect", required=True)
    ap.add_argument("--key", required=True)
    ap.add_argument("--type", required=True, help="the ROS 2 type named in the encoding")
    ap.add_argument("--nan", required=True, help="a CDR payload holding a NaN")
    ap.add_argument("--garbage", required=True, help="bytes that decode to nothing")
    ap.add_argument("--rate", type=float, default=100_000.0, help="payloads a second")
    ap.add_argument("--duration", type=float, default=3.0)
    args = ap.parse_args()
    with open(args.nan, "rb") as f:
        nan = f.read()
    with open(args.garbage, "rb") as f:
        garbage = f.read()
    oversized = b"\x5a" * (2 << 20)

    conf = zenoh.Config()
    # scouting off: this peer goes where it is told
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps([args.connect]))
    s = zenoh.open(conf)
    pub = s.declare_publisher(args.key, encoding=zenoh.Encoding(f"application/cdr;{args.type}"))
    # paced in bursts of 500: the rate asked, not the machine's most
    sent, t0 = 0, time.monotonic()
    while (elapsed := time.monotonic() - t0) < args.duration:
        ahead = sent / args.rate - elapsed
        if ahead > 0:
            time.sleep(ahead)
        for _ in range(500):
            sent += 1
            k = sent % 5000
            payload = oversized if k == 1 else nan if k % 10 == 0 else garbage
            pub.put(payload, attachment=sent.to_bytes(8, "little"))
    seconds = time.monotonic() - t0
    pub.undeclare()
    try:
        s.close()
    except zenoh.ZError as e:
        print(f"note: closing the session: {e}", file=sys.stderr)
    print(json.dumps({"sent": sent, "seconds": seconds}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
