#!/usr/bin/env python3
"""Candump logs for the face end-to-end test (tests/face/run.sh): one per support PC.

Every support of the face gets a hold attitude of its own (height, pitch, pressures); its log
ramps the column lengths linearly from a lowered pose (2000 mm, pitch 0) to the hold lengths
over --ramp seconds, then HOLDS them constant for --hold seconds, frames every 10 ms. The
pressures are the normal setting pressures (26 / 25 MPa) during the ramp and the hold
pressures after it (a pressure ramp from zero would raise and clear not_set on every support),
so the alarm-worthy states below begin at the end of the ramp. Constant inputs give constant published attitudes, so the values the surface page
shows can be compared with what the daemons published deterministically.

Hold targets (support n = 1..24): height 2150.02 + 17.3 (n - 1) mm, pitch -1.198 + 0.11 (n - 1)
deg, front pressure 26 MPa, rear 25 MPa. The targets sit 0.03 mm / 0.003 deg away from a
rounding boundary of the page's 1 / 2 decimals, far more than the micrometre quantisation of
the frames moves the solved attitude. A few supports are in an alarm-worthy state under the
default rules of config/examples/alarm.toml:
    support  5 (pc1): pressures 12 / 11.5 MPa       -> not_set (below 20 MPa)
    support  7 (pc1): pitch +6.002 deg              -> pitch_head_up (above 5 deg)
    support 18 (pc2): pressures 32.5 / 32 MPa       -> yield (above 31.29 MPa)

The hold lengths come from the solver itself (`shieldpose solve --batch`, inverse), as in
daemon/demo/gen_demo_log.py. Frames use the default layout (config/examples/face.toml): node n
sends 0x180+n (FL, FR lengths, u32 LE micrometres), 0x280+n (RL, RR) and 0x380+n (pressures FL
FR RL RR, u16 LE, 0.01 MPa). The left and right column of a group differ by 2 mm (mean = the
solved length).

Usage (repository root):
    python3 tests/face/gen_logs.py --out DIR [--pc pc1=1-12 --pc pc2=13-24] [--ramp S] [--hold S]
Writes DIR/<pc>.log and DIR/targets.json (per support: pc, wanted height/pitch, pressures,
solved front/rear lengths, expected alarm rule or null).
"""
import argparse
import csv
import io
import json
import os
import struct
import subprocess
import sys

DT_S = 0.01
T0 = 1765600000.0  # fixed epoch: reproducible logs (the daemon rebases timestamps)
LOWERED = (2000.0, 0.0)
ALARMS = {5: "not_set", 7: "pitch_head_up", 18: "yield"}


def target(n: int):
    """Hold height (mm), pitch (deg), front and rear pressure (MPa) of support n."""
    h = 2150.02 + 17.3 * (n - 1)
    pitch = -1.198 + 0.11 * (n - 1)
    pf, pr = 26.0, 25.0
    if n == 5:
        pf, pr = 12.0, 11.5
    if n == 7:
        pitch = 6.002
    if n == 18:
        pf, pr = 32.5, 32.0
    return h, pitch, pf, pr


def parse_range(text: str):
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out.extend(range(int(a), int(b or a) + 1))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shieldpose", default="target/release/shieldpose", help="the shieldpose binary")
    ap.add_argument("--out", required=True, help="output directory")
    ap.add_argument("--pc", action="append", default=[], help="NAME=SUPPORTS, e.g. pc1=1-12 (repeatable)")
    ap.add_argument("--ramp", type=float, default=3.0, help="ramp duration, s (default 3)")
    ap.add_argument("--hold", type=float, default=150.0, help="hold duration, s (default 150)")
    args = ap.parse_args()
    pcs = [(p.split("=", 1)[0], parse_range(p.split("=", 1)[1])) for p in (args.pc or ["pc1=1-12", "pc2=13-24"])]
    ids = [n for _, sup in pcs for n in sup]
    if len(ids) != len(set(ids)) or not all(1 <= n <= 255 for n in ids):
        print("support ids must be unique across the face and within 1..255", file=sys.stderr)
        return 2
    if not os.path.exists(args.shieldpose):
        print(f"missing {args.shieldpose}: cargo build --release -p shieldpose-tools", file=sys.stderr)
        return 2

    wanted = [LOWERED] + [target(n)[:2] for n in ids]
    batch = "height_mm,pitch_deg\n" + "".join(f"{h!r},{p!r}\n" for h, p in wanted)
    out = subprocess.run([args.shieldpose, "solve", "--batch", "-"], input=batch, capture_output=True,
                         text=True, check=True).stdout
    solved = list(csv.DictReader(io.StringIO(out)))
    assert len(solved) == len(wanted)
    for (h, p), s in zip(wanted, solved):
        if s["status"] != "converged":
            raise SystemExit(f"inverse solve says {s['status']} for h={h} pitch={p}")
    low = (float(solved[0]["front_mm"]), float(solved[0]["rear_mm"]))
    lengths = {n: (float(s["front_mm"]), float(s["rear_mm"])) for n, s in zip(ids, solved[1:])}

    os.makedirs(args.out, exist_ok=True)
    um = lambda x: struct.pack("<I", int(round(x * 1000.0)))
    cp = lambda v: struct.pack("<H", int(round(v * 100.0)))
    ramp_steps = int(round(args.ramp / DT_S))
    steps = ramp_steps + int(round(args.hold / DT_S)) + 1
    targets = {}
    for pc, supports in pcs:
        # The hold frames never change: build each support's payloads once.
        hold = {}
        for n in supports:
            s1, s2 = lengths[n]
            _, _, pf, pr = target(n)
            hold[n] = (um(s1 + 1.0) + um(s1 - 1.0), um(s2 + 1.0) + um(s2 - 1.0),
                       cp(pf) + cp(pf) + cp(pr) + cp(pr))
        # Normal setting pressures during the ramp, so that every alarm is raised after the ramp,
        # when the bridges are surely carrying alarm records.
        ramp_pressures = cp(26.0) * 2 + cp(25.0) * 2
        path = os.path.join(args.out, f"{pc}.log")
        with open(path, "w") as f:
            for k in range(steps):
                for j, n in enumerate(supports):
                    if k < ramp_steps:
                        a = k / ramp_steps
                        s1 = low[0] + (lengths[n][0] - low[0]) * a
                        s2 = low[1] + (lengths[n][1] - low[1]) * a
                        frames = (um(s1 + 1.0) + um(s1 - 1.0), um(s2 + 1.0) + um(s2 - 1.0), ramp_pressures)
                    else:
                        frames = hold[n]
                    ts = T0 + k * DT_S + j * 0.0002
                    for i, (base, data) in enumerate(zip((0x180, 0x280, 0x380), frames)):
                        f.write(f"({ts + i * 0.00005:.6f}) can0 {base + n:03X}#{data.hex().upper()}\n")
        for n in supports:
            h, p, pf, pr = target(n)
            targets[n] = {"pc": pc, "height_mm": h, "pitch_deg": p, "p_front_mpa": pf, "p_rear_mpa": pr,
                          "front_mm": lengths[n][0], "rear_mm": lengths[n][1], "alarm": ALARMS.get(n)}
        print(f"wrote {path}: {steps * 3 * len(supports)} frames, supports {supports[0]}-{supports[-1]}, "
              f"ramp {args.ramp:g} s, hold {args.hold:g} s")
    with open(os.path.join(args.out, "targets.json"), "w") as f:
        json.dump({"ramp_s": args.ramp, "hold_s": args.hold, "supports": targets}, f, indent=1, sort_keys=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
