#!/usr/bin/env python3
"""What the daemons published, for tests/face/run.sh: the browser compares the page with this.

Reads, per support PC, the JSON Lines that `shieldpose log --format jsonl` wrote inside that
PC's namespace (from the PC's own iceoryx2 services) and the stderr of the PC's
`shieldpose alarm` (its `ALARM raised` / `alarm cleared` lines), and writes one JSON file:

    {"pcs": ["pc1", "pc2"],
     "supports": {"<id>": {"pc", "height_mm", "pitch_deg", "flags", "samples", "alarm"}},
     "alarms": [{"pc", "rule", "support"}]}

`alarm` is the per-support rule active on the PC at the end of its alarm log (null if none).
Checks, one PASS/FAIL line each (exit 1 if any failed):
  published-<pc>         every support of the PC in the log, no other support
  constant-<pc>          each support's height_mm and pitch_deg identical in every logged sample
                         (the logs hold constant lengths: the page is compared with exact values)
  flags-<pc>             no support flagged other than HELD (no STALE, MISSING, solver failure)
  alarms-<pc>            the per-support alarms active on the PC are the ones the generated
                         logs are made to raise (targets.json: not_set, pitch_head_up, yield)

Usage: published.py --targets targets.json --pc NAME=LOGDIR:ALARMLOG... --out published.json
"""
import argparse
import glob
import json
import os
import re
import sys

ALARM_LINE = re.compile(r'(ALARM raised|alarm cleared) rule="?([a-z_]+)"? support=(\d+)')
BENIGN_FLAGS = {"", "HELD"}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--targets", required=True)
    ap.add_argument("--pc", action="append", required=True, help="NAME=LOGDIR:ALARMLOG")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    targets = json.load(open(args.targets))["supports"]
    failed = 0

    def result(ok, name, detail):
        nonlocal failed
        failed += 0 if ok else 1
        print(f"{'PASS' if ok else 'FAIL'} {name} {detail}")

    out = {"pcs": [], "supports": {}, "alarms": []}
    for spec in args.pc:
        pc, _, rest = spec.partition("=")
        logdir, _, alarmlog = rest.partition(":")
        out["pcs"].append(pc)
        want_ids = sorted(int(n) for n, t in targets.items() if t["pc"] == pc)
        rows = {}
        for path in sorted(glob.glob(os.path.join(logdir, "*.jsonl"))):
            if "-alarms-" in os.path.basename(path):
                continue
            with open(path) as f:
                for line in f:
                    line = line.strip()
                    if not line:
                        continue
                    try:
                        r = json.loads(line)
                    except json.JSONDecodeError:
                        continue  # a last line cut by the logger's stop
                    rows.setdefault(int(r["support"]), []).append(r)
        got = sorted(rows)
        result(got == want_ids and all(rows[n] for n in got), f"published-{pc}",
               f"supports {got[0] if got else '-'}..{got[-1] if got else '-'} ({len(got)}), "
               f"{min((len(v) for v in rows.values()), default=0)} samples each" if got == want_ids
               else f"supports in the log {got}, want {want_ids}")
        varying, flagged = [], []
        for n in got:
            hs = {r["height_mm"] for r in rows[n]}
            ps = {r["pitch_deg"] for r in rows[n]}
            if len(hs) != 1 or len(ps) != 1:
                varying.append(f"{n}: {len(hs)} heights {min(hs, default=None)}..{max(hs, default=None)}, {len(ps)} pitches")
            fl = {r["flags"] or "" for r in rows[n]}
            if not fl <= BENIGN_FLAGS:
                flagged.append(f"{n}: {sorted(fl - BENIGN_FLAGS)}")
            last = rows[n][-1]
            out["supports"][str(n)] = {"pc": pc, "height_mm": last["height_mm"], "pitch_deg": last["pitch_deg"],
                                       "flags": last["flags"], "samples": len(rows[n]), "alarm": None}
        result(not varying and bool(got), f"constant-{pc}",
               "height_mm and pitch_deg identical in every sample of every support" if not varying
               else "; ".join(varying))
        result(not flagged and bool(got), f"flags-{pc}", "no flags but HELD" if not flagged else "; ".join(flagged))

        active = {}
        if alarmlog and os.path.exists(alarmlog):
            with open(alarmlog, errors="replace") as f:
                for line in f:
                    m = ALARM_LINE.search(re.sub(r"\x1b\[[0-9;]*m", "", line))
                    if m:
                        key = (m.group(2), int(m.group(3)))
                        active[key] = m.group(1).startswith("ALARM")
        per_support = sorted((rule, n) for (rule, n), on in active.items() if on and n != 0)
        want = sorted((t["alarm"], int(n)) for n, t in targets.items() if t["pc"] == pc and t["alarm"])
        result(per_support == want, f"alarms-{pc}",
               f"active on {pc}: {' '.join(f'{r}@{n}' for r, n in per_support) or 'none'}"
               + ("" if per_support == want else f"; want {' '.join(f'{r}@{n}' for r, n in want) or 'none'}"))
        for rule, n in per_support:
            out["alarms"].append({"pc": pc, "rule": rule, "support": n})
            if str(n) in out["supports"]:
                out["supports"][str(n)]["alarm"] = rule
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1, sort_keys=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
