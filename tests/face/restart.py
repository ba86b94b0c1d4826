#!/usr/bin/env python3
"""The surface-restart step of tests/face/run.sh: after the orchestrator killed `shieldpose face`
(SIGKILL, as a crash or a power loss of the surface) and started it again, polls its /api/pcs
until every --pcs PC is back, and prints one PASS/FAIL line per check and a TIMING line.

Run inside the surface namespace right after the new face process was started; --since is the
moment of the kill (unix seconds, the host's clock). The bridges are left alone: each one's Zenoh
client must notice its session gone (the link lease) and reconnect by itself once the new router
listens. Polls that fail (the web server not up yet) are counted, never taken as a state.

  surface-restart            every --pcs PC `online: true` within --limit s of the kill
  surface-restart-attitudes  within --limit s too: each one's `last_attitude_ns` past --since,
                             `stale: false`, and every one of its supports on /api/face neither
                             `offline` nor `stale`, with the published height and pitch (--expect,
                             the page's tolerances, as in linkcut.py)

--max (s) is how long it polls before it gives up (longer than --limit, so that a time over the
limit is still measured and printed). Exit status 0 when both checks passed, 1 otherwise.
"""
import argparse
import json
import sys
import time

from linkcut import get, unlike_published


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--url", required=True, help="the surface, e.g. http://10.77.1.1:8080")
    ap.add_argument("--pcs", required=True, help="comma-separated PCs that must come back")
    ap.add_argument("--since", type=float, required=True, help="unix s of the kill")
    ap.add_argument("--limit", type=float, required=True)
    ap.add_argument("--max", type=float, required=True)
    ap.add_argument("--interval", type=float, default=0.1)
    ap.add_argument("--expect", required=True, help="published.json")
    a = ap.parse_args()
    pcs_wanted = [p for p in a.pcs.split(",") if p]
    since_ns = int(a.since * 1e9)
    expect = json.load(open(a.expect))["supports"]
    online_at = {}
    attitude_at = {}
    polls = errors = 0
    last = {}
    detail = {}
    while len(attitude_at) < len(pcs_wanted) and time.time() - a.since <= a.max:
        t = time.time()
        try:
            pcs = {p["pc"]: p for p in get(f"{a.url}/api/pcs")}
            fresh = [p for p in pcs_wanted if p not in attitude_at and pcs.get(p, {}).get("online") is True
                     and (pcs[p].get("last_attitude_ns") or 0) > since_ns and pcs[p].get("stale") is False]
            face = get(f"{a.url}/api/face") if fresh else None
        except Exception:  # the new process's web server is not up yet, or a poll timed out
            errors += 1
            time.sleep(a.interval)
            continue
        polls += 1
        last = pcs
        for p in pcs_wanted:
            if p not in online_at and pcs.get(p, {}).get("online") is True:
                online_at[p] = t
        for p in fresh:
            bad = unlike_published(face, expect, p)
            if bad:
                detail[p] = "not yet: " + ", ".join(bad[:4])
            else:
                attitude_at[p] = t
        time.sleep(max(0.0, a.interval - (time.time() - t)))

    polled = f"{polls} polls every {a.interval * 1000:.0f} ms" + (f", {errors} failed" if errors else "")
    ok = True

    def result(passed: bool, name: str, text: str):
        nonlocal ok
        ok = ok and passed
        print(f"{'PASS' if passed else 'FAIL'} {name} {text}")

    def check(name: str, timing: str, at: dict, missing, what: str, tail: str = ""):
        """One check over every PC: passed when each reached `at` within --limit; the time of
        the last one goes to the TIMING line, `missing(p)` says how a PC that did not stood."""
        s = max(at[p] - a.since for p in pcs_wanted) if len(at) == len(pcs_wanted) else None
        each = ", ".join(f"{p} {at[p] - a.since:.2f} s" if p in at else f"{p} {missing(p)}"
                         for p in pcs_wanted)
        result(s is not None and s <= a.limit, name, f"{what}{each} (limit {a.limit:g} s{tail})")
        print(f"TIMING {timing}={'none' if s is None else f'{s:.3f}'}")

    check("surface-restart", "restart_online_s", online_at,
          lambda p: f"online={last.get(p, {}).get('online')}",
          "the surface's face process killed and started again, the bridges left alone: "
          "/api/pcs showed every PC online again after ", f"; {polled}")
    check("surface-restart-attitudes", "restart_attitude_s", attitude_at,
          lambda p: detail.get(p, "no fresh attitude"),
          "attitudes sent after the kill, stale=false, every support with the published values: ")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
