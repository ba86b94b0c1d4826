#!/usr/bin/env python3
"""Generates daemon/demo/face-demo.log, the candump log `cargo run --release` replays.

Six supports go through a working cycle, staggered by two seconds each: lowered at 2000 mm,
raised and set against the roof (pressure to the 25 MPa setting pressure), roof weighting (the
pressure climbs to the 31.3 MPa yield pressure of the 5200 kN rating while the roof converges a
few millimetres), lowering by 150 mm (pressure falls), hold. Column lengths come from the
solver itself: the wanted (height, pitch) of every sample goes through `shieldpose solve --batch`
(the inverse kinematics), and the left and right columns of a group differ by a few mm.

Frames use the default layout (config/examples/face.toml): node n sends 0x180+n (front-left,
front-right lengths, u32 LE micrometres), 0x280+n (rear-left, rear-right) and 0x380+n (the four
pressures, u16 LE, 0.01 MPa), every 100 ms.

Run from the repository root:  python3 daemon/demo/gen_demo_log.py [--shieldpose PATH]
"""
import argparse
import csv
import io
import math
import os
import struct
import subprocess
import sys

SUPPORTS = 6
DT_S = 0.1
DURATION_S = 40.0
T0 = 1765600000.0  # fixed epoch so the log is reproducible; the daemon rebases timestamps


def attitude(n: int, t: float):
    """Wanted height (mm), pitch (deg), front/rear pressure (MPa) of support n at time t."""
    t = t - 2.0 * (n - 1)
    roof = 2450.0 + 12.0 * n  # the roof is not flat along the face
    low = 2000.0
    if t < 3.0:
        h, p_front = low, 0.4
    elif t < 9.0:  # raising, unloaded
        h, p_front = low + (roof - low) * (t - 3.0) / 6.0, 1.5
    elif t < 10.0:  # setting: pressure to 25 MPa
        h, p_front = roof, 1.5 + 23.5 * (t - 9.0)
    elif t < 22.0:  # roof weighting: convergence, pressure to yield
        h = roof - 0.4 * (t - 10.0)
        p_front = min(25.0 + 0.6 * (t - 10.0), 31.3)
    elif t < 24.0:  # lowering: pressure released first
        h, p_front = roof - 4.8, max(31.3 - 15.0 * (t - 22.0), 0.5)
    elif t < 29.0:
        h, p_front = roof - 4.8 - 150.0 * (t - 24.0) / 5.0, 0.5
    else:
        h, p_front = roof - 154.8, 0.4
    pitch = 0.4 * math.sin(0.3 * t + n)  # a little head-up / head-down working
    p_rear = p_front * 0.96
    return h, pitch, p_front, p_rear


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shieldpose", default="target/release/shieldpose", help="the shieldpose binary")
    ap.add_argument("--out", default="daemon/demo/face-demo.log")
    args = ap.parse_args()
    if not os.path.exists(args.shieldpose):
        print(f"missing {args.shieldpose}: run `cargo build --release -p shieldpose-tools` first", file=sys.stderr)
        return 2
    steps = int(round(DURATION_S / DT_S)) + 1
    rows = []
    for k in range(steps):
        for n in range(1, SUPPORTS + 1):
            rows.append((k, n) + attitude(n, k * DT_S))
    batch = "height_mm,pitch_deg\n" + "".join(f"{h:.6f},{p:.6f}\n" for (_, _, h, p, _, _) in rows)
    out = subprocess.run([args.shieldpose, "solve", "--batch", "-"], input=batch, capture_output=True, text=True,
                         check=True).stdout
    solved = list(csv.DictReader(io.StringIO(out)))
    assert len(solved) == len(rows)
    lines = []
    for (k, n, h, p, pf, pr), s in zip(rows, solved):
        if s["status"] != "converged":
            raise SystemExit(f"support {n} t={k * DT_S:.1f}: inverse solve says {s['status']} for h={h} pitch={p}")
        s1, s2 = float(s["front_mm"]), float(s["rear_mm"])
        d = 2.0 + 0.5 * n  # left-right difference of the group, mm
        um = lambda x: struct.pack("<I", int(round(x * 1000.0)))
        ts = T0 + k * DT_S + n * 0.0013
        front = um(s1 + d / 2) + um(s1 - d / 2)
        rear = um(s2 + d / 2) + um(s2 - d / 2)
        pres = b"".join(struct.pack("<H", int(round(v * 100.0))) for v in (pf, pf * 1.01, pr, pr * 0.99))
        for i, (can_id, data) in enumerate(((0x180 + n, front), (0x280 + n, rear), (0x380 + n, pres))):
            lines.append((ts + i * 0.0002, f"({ts + i * 0.0002:.6f}) can0 {can_id:03X}#{data.hex().upper()}"))
    lines.sort()
    with open(args.out, "w") as f:
        f.write("\n".join(line for _, line in lines) + "\n")
    print(f"wrote {args.out}: {len(lines)} frames, {SUPPORTS} supports, {DURATION_S:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
