#!/usr/bin/env python3
"""The cut-cable step of tests/face/run.sh: polls the surface's /api/pcs while a PC's link is
silent (the orchestrator drops every packet on both ends of the veth, no FIN, no RST) and after
it is back, and prints one PASS/FAIL line per check and a TIMING line per measured time.

Run inside the surface namespace (the API listens on the surface's address only), right after
the orchestrator cut or restored the link; --since is that moment (unix seconds, the host's
clock: the namespaces share it), so the start-up of this script counts against the limit.

  --phase cut      polls every --interval s until --pc is `online: false`, then on until
                   --hold s after the cut (the orchestrator restores the link after that):
    cut-offline          within --limit s, and its supports on /api/face all `offline`
    cut-held-offline     `online: false` at every poll from then until --hold
    cut-others-online    every --others PC `online: true` at every poll meanwhile
  --phase restore  polls until --pc is online again and its attitudes arrive:
    cut-reconnect        --pc `online: true` within --limit s (its bridge was not restarted:
                         its Zenoh client reconnects by itself)
    cut-attitudes        within --limit s too: its `last_attitude_ns` is past --since (samples
                         sent after the restore), `stale: false`, and every one of its supports
                         on /api/face neither `offline` nor `stale`, with the published height
                         and pitch (--expect, the page's tolerances 0.05 mm / 0.005 deg)
    reconnect-others-online  every --others PC online at every poll meanwhile

--max (s) is how long it polls before it gives up (longer than --limit, so that a time over the
limit is still measured and printed). Every poll goes to --trace as a JSON line.
Exit status 0 when every check passed, 1 otherwise.
"""
import argparse
import json
import sys
import time
import urllib.request

TOL_HEIGHT_MM = 0.05
TOL_PITCH_DEG = 0.005
REPR_EPS = 1e-9


def get(url: str):
    with urllib.request.urlopen(url, timeout=1) as r:
        return json.loads(r.read())


def unlike_published(face: dict, expect: dict, pc: str) -> list:
    """What keeps `pc`'s supports on /api/face (`face`) from showing the published values of
    published.json (`expect`): missing, offline or stale supports and values off by more than the
    page's tolerances, one short text each; empty when every one of them shows its value."""
    sup = {s["support_id"]: s for s in face["supports"] if s["pc"] == pc}
    bad = []
    for i in sorted(int(i) for i, s in expect.items() if s["pc"] == pc):
        s, w = sup.get(i), expect[str(i)]
        if s is None:
            bad.append(f"{i} missing")
        elif s["state"] in ("offline", "stale"):
            bad.append(f"{i} {s['state']}")
        elif (abs(s["height_mm"] - w["height_mm"]) > TOL_HEIGHT_MM + REPR_EPS
              or abs(s["pitch_deg"] - w["pitch_deg"]) > TOL_PITCH_DEG + REPR_EPS):
            bad.append(f"{i} height {s['height_mm']:.4f} pitch {s['pitch_deg']:.5f}"
                       f" (published {w['height_mm']:.4f} {w['pitch_deg']:.5f})")
    return bad


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--url", required=True, help="the surface, e.g. http://10.77.1.1:8080")
    ap.add_argument("--phase", choices=["cut", "restore"], required=True)
    ap.add_argument("--pc", required=True, help="the PC whose link was cut")
    ap.add_argument("--others", default="", help="comma-separated PCs that must stay online")
    ap.add_argument("--since", type=float, required=True, help="unix s of the cut / restore")
    ap.add_argument("--limit", type=float, required=True)
    ap.add_argument("--max", type=float, required=True)
    ap.add_argument("--interval", type=float, default=0.1)
    ap.add_argument("--hold", type=float, default=0.0, help="cut phase: poll until this s after the cut")
    ap.add_argument("--expect", help="published.json (restore phase)")
    ap.add_argument("--trace", required=True)
    a = ap.parse_args()
    others = [p for p in a.others.split(",") if p]
    since_ns = int(a.since * 1e9)
    expect = json.load(open(a.expect))["supports"] if a.expect else {}
    mine = sorted(int(i) for i, s in expect.items() if s["pc"] == a.pc)

    def need_face(me, online_at):
        """/api/face is read only at the poll that may end the phase."""
        if a.phase == "cut":
            return me.get("online") is False and offline_at is None
        return ((online_at is not None or me.get("online") is True)
                and (me.get("last_attitude_ns") or 0) > since_ns and me.get("stale") is False)

    polls = errors = 0
    others_bad = []  # (t, pc, online) of every poll where another PC was not online
    online_at = attitude_at = offline_at = None
    all_off = False
    polls_to_offline = 0
    held = 0           # polls after the offline one, up to --hold
    back_online = []   # t of the polls among them where the PC was not offline
    last = {}
    supports_detail = ""
    with open(a.trace, "a") as trace:
        while True:
            t = time.time()
            if t - a.since > a.max:
                break
            try:
                pcs = {p["pc"]: p for p in get(f"{a.url}/api/pcs")}
                face = get(f"{a.url}/api/face") if need_face(pcs.get(a.pc, {}), online_at) else None
            except Exception as e:  # a poll that fails counts as an error, never as a state
                errors += 1
                trace.write(json.dumps({"phase": a.phase, "t": round(t - a.since, 3), "error": str(e)}) + "\n")
                time.sleep(a.interval)
                continue
            polls += 1
            me = pcs.get(a.pc, {})
            last = me
            trace.write(json.dumps({"phase": a.phase, "t": round(t - a.since, 3),
                                    **{p: {k: v.get(k) for k in ("online", "stale", "last_attitude_ns")}
                                       for p, v in pcs.items()}}) + "\n")
            for o in others:
                if pcs.get(o, {}).get("online") is not True:
                    others_bad.append((round(t - a.since, 3), o, pcs.get(o, {}).get("online")))
            if a.phase == "cut":
                if offline_at is not None:
                    held += 1
                    if me.get("online") is not False:
                        back_online.append(round(t - a.since, 3))
                    if t - a.since >= a.hold:
                        break
                elif me.get("online") is False:
                    offline_at = t
                    polls_to_offline = polls
                    states = [s["state"] for s in face["supports"] if s["pc"] == a.pc]
                    n_off = sum(st == "offline" for st in states)
                    supports_detail = f"{n_off} of its {len(states)} supports offline"
                    all_off = bool(states) and n_off == len(states)
                    if t - a.since >= a.hold:
                        break
            else:
                if online_at is None and me.get("online") is True:
                    online_at = t
                if (online_at is not None and (me.get("last_attitude_ns") or 0) > since_ns
                        and me.get("stale") is False):
                    bad = unlike_published(face, expect, a.pc)
                    if not bad:
                        attitude_at = t
                        states = sorted({s["state"] for s in face["supports"] if s["pc"] == a.pc})
                        supports_detail = (f"its {len(mine)} supports {'/'.join(states)} with the "
                                           f"published values")
                        break
                    supports_detail = "not yet: " + ", ".join(bad[:4])
            time.sleep(max(0.0, a.interval - (time.time() - t)))

    ok = True

    def result(passed: bool, name: str, detail: str):
        nonlocal ok
        ok = ok and passed
        print(f"{'PASS' if passed else 'FAIL'} {name} {detail}")

    def secs(at):
        return None if at is None else at - a.since

    polled = f"{polls} polls every {a.interval * 1000:.0f} ms" + (f", {errors} failed" if errors else "")
    others_line = (f"{','.join(others)} online at every one of {polls} polls"
                   if not others_bad else
                   f"not online at {len(others_bad)} of {polls} polls, first {others_bad[0]}")
    if a.phase == "cut":
        s = secs(offline_at)
        result(s is not None and s <= a.limit and all_off, "cut-offline",
               f"{a.pc}'s link cut silently: " +
               (f"/api/pcs showed {a.pc} online=false after {s:.2f} s (limit {a.limit:g} s), "
                f"{supports_detail} (poll {polls_to_offline}, every {a.interval * 1000:.0f} ms"
                f"{f', {errors} failed' if errors else ''})" if s is not None else
                f"{a.pc} still online={last.get('online')} after {a.max:g} s ({polled})"))
        print(f"TIMING cut_offline_s={'none' if s is None else f'{s:.3f}'}")
        if s is not None:
            result(not back_online, "cut-held-offline",
                   f"{a.pc} online=false at every one of {held} polls from then until {a.hold:g} s after the cut"
                   if not back_online else
                   f"{a.pc} not offline at {len(back_online)} of {held} polls before {a.hold:g} s, first at {back_online[0]} s")
        else:
            result(False, "cut-held-offline", f"{a.pc} never offline")
        result(not others_bad and polls > 0, "cut-others-online", f"during the cut of {a.pc}: {others_line}")
    else:
        s, sa = secs(online_at), secs(attitude_at)
        result(s is not None and s <= a.limit, "cut-reconnect",
               f"{a.pc}'s link restored: " +
               (f"/api/pcs showed {a.pc} online=true after {s:.2f} s (limit {a.limit:g} s; "
                f"its bridge was not restarted)" if s is not None else
                f"{a.pc} still online={last.get('online')} after {a.max:g} s") + f" ({polled})")
        print(f"TIMING reconnect_s={'none' if s is None else f'{s:.3f}'}")
        la = last.get("last_attitude_ns")
        result(sa is not None and sa <= a.limit, "cut-attitudes",
               f"{a.pc}'s attitudes again: " +
               (f"last_attitude_ns {(la - since_ns) / 1e9:+.2f} s after the restore, stale=false, "
                f"{supports_detail}, {sa:.2f} s after the restore (limit {a.limit:g} s)"
                if sa is not None else
                f"after {a.max:g} s last_attitude_ns={la} "
                f"({'none' if not la else f'{(la - since_ns) / 1e9:+.2f} s from the restore'}), "
                f"stale={last.get('stale')}; {supports_detail}"))
        print(f"TIMING reconnect_attitude_s={'none' if sa is None else f'{sa:.3f}'}")
        result(not others_bad and polls > 0, "reconnect-others-online",
               f"from the restore of {a.pc} until its attitudes: {others_line}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
