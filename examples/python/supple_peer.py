#!/usr/bin/env python3
"""A Python peer of a running supple deployment, over Zenoh.

It subscribes to supple's keys and decodes every supple message (PoseStamped,
WrenchStamped, JointState, Impedance) with a CDR reader (pycdr2), printing one JSON
object a line; and it publishes a WrenchStamped that a supple pipeline reads through a
`zenoh-source` node (or in place of a host's output). The wire format is supple's (README,
"One pipeline over several machines"): key `supple/<pipeline>/<node>/<port>`, payload
CDR with the header 00 01 00 00, encoding `application/cdr;<ros2 type>`, attachment the
publisher's sequence number (u64 little-endian).

    python3 -m pip install eclipse-zenoh pycdr2
    # print five messages of a running pipeline (connect to any of its hosts)
    python3 examples/python/supple_peer.py echo 'supple/**' --connect tcp/127.0.0.1:7461 --count 5
    # publish a 5 N push along x on lab/ft/wrench, 100 times a second for 3 s
    python3 examples/python/supple_peer.py publish lab/ft/wrench --force 5 0 0 --rate 100 --duration 3 \\
        --connect tcp/127.0.0.1:7461
"""

import argparse
import collections
import json
import sys
import time
from dataclasses import asdict, dataclass

import zenoh
from pycdr2 import IdlStruct
from pycdr2.types import array, float64, int32, sequence, uint32


@dataclass
class Time(IdlStruct, typename="builtin_interfaces/msg/Time"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs/msg/Header"):
    stamp: Time
    frame_id: str


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs/msg/Vector3"):
    x: float64
    y: float64
    z: float64


@dataclass
class Point(IdlStruct, typename="geometry_msgs/msg/Point"):
    x: float64
    y: float64
    z: float64


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs/msg/Quaternion"):
    x: float64
    y: float64
    z: float64
    w: float64


@dataclass
class Pose(IdlStruct, typename="geometry_msgs/msg/Pose"):
    position: Point
    orientation: Quaternion


@dataclass
class PoseStamped(IdlStruct, typename="geometry_msgs/msg/PoseStamped"):
    header: Header
    pose: Pose


@dataclass
class Wrench(IdlStruct, typename="geometry_msgs/msg/Wrench"):
    force: Vector3
    torque: Vector3


@dataclass
class WrenchStamped(IdlStruct, typename="geometry_msgs/msg/WrenchStamped"):
    header: Header
    wrench: Wrench


@dataclass
class JointState(IdlStruct, typename="sensor_msgs/msg/JointState"):
    header: Header
    name: sequence[str]
    position: sequence[float64]
    velocity: sequence[float64]
    effort: sequence[float64]


@dataclass
class Impedance(IdlStruct, typename="supple_msgs/msg/Impedance"):
    header: Header
    stiffness: array[float64, 9]
    damping: array[float64, 9]
    force: Vector3
    activations: sequence[float64]
    safe_mode: bool


TYPES = {t.__idl_typename__: t for t in (PoseStamped, WrenchStamped, JointState, Impedance)}


def session(args):
    conf = zenoh.Config()
    # scouting off: this peer goes where it is told, as supple's hosts do
    conf.insert_json5("scouting/multicast/enabled", "false")
    if args.connect:
        conf.insert_json5("connect/endpoints", json.dumps(args.connect))
    if args.listen:
        conf.insert_json5("listen/endpoints", json.dumps(args.listen))
    return zenoh.open(conf)


def close(s):
    """Closes the session; a close that times out (a loaded machine) is not the peer's failure."""
    try:
        s.close()
    except zenoh.ZError as e:
        print(f"note: closing the session: {e}", file=sys.stderr)


def echo(args):
    s = session(args)
    # a callback into a bounded deque: Zenoh's thread never waits for this one (a full
    # channel would block it, and the session's close with it)
    samples = collections.deque(maxlen=100_000)
    sub = s.declare_subscriber(args.key_expr, samples.append)
    deadline = time.monotonic() + args.duration
    shown = 0
    while shown < args.count and time.monotonic() < deadline:
        if not samples:
            time.sleep(0.001)
            continue
        sample = samples.popleft()
        encoding = str(sample.encoding)
        name = encoding.split(";", 1)[1] if ";" in encoding else ""
        if name not in TYPES:
            print(f"{sample.key_expr}: encoding {encoding!r} names no supple type", file=sys.stderr)
            continue
        msg = TYPES[name].deserialize(sample.payload.to_bytes())
        seq = int.from_bytes(sample.attachment.to_bytes(), "little") if sample.attachment is not None else None
        stamp = msg.header.stamp
        print(json.dumps({"key": str(sample.key_expr), "type": name, "seq": seq,
                          "stamp_ns": stamp.sec * 1_000_000_000 + stamp.nanosec, "message": asdict(msg)}), flush=True)
        shown += 1
    sub.undeclare()
    close(s)
    return 0 if shown == args.count else 1


def publish(args):
    s = session(args)
    pub = s.declare_publisher(args.key, encoding=zenoh.Encoding("application/cdr;geometry_msgs/msg/WrenchStamped"))
    period = 1.0 / args.rate
    n = int(args.duration * args.rate)
    for seq in range(1, n + 1):
        now = time.time_ns()  # Unix time, as supple's wall clock stamps
        m = WrenchStamped(Header(Time(now // 1_000_000_000, now % 1_000_000_000), args.frame),
                          Wrench(Vector3(*args.force), Vector3(0.0, 0.0, 0.0)))
        pub.put(m.serialize(), attachment=seq.to_bytes(8, "little"))
        time.sleep(period)
    close(s)
    return 0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--connect", action="append", default=[], help="a Zenoh endpoint, such as tcp/127.0.0.1:7461")
    ap.add_argument("--listen", action="append", default=[], help="an endpoint to listen on")
    sub = ap.add_subparsers(dest="cmd", required=True)
    e = sub.add_parser("echo", help="print decoded messages as JSON lines")
    e.add_argument("key_expr")
    e.add_argument("--count", type=int, default=10)
    e.add_argument("--duration", type=float, default=30.0, help="give up after this many seconds")
    p = sub.add_parser("publish", help="publish a constant WrenchStamped")
    p.add_argument("key")
    p.add_argument("--force", type=float, nargs=3, default=[1.0, 0.0, 0.0])
    p.add_argument("--frame", default="ft_sensor")
    p.add_argument("--rate", type=float, default=100.0)
    p.add_argument("--duration", type=float, default=3.0)
    args = ap.parse_args()
    return echo(args) if args.cmd == "echo" else publish(args)


if __name__ == "__main__":
    sys.exit(main())
