#!/usr/bin/env python3
"""A static stand-in for the surface page (tests/face/run.sh --stub): proves the browser path.

Writes DIR/index.html following the face page's DOM contract (tests/face/README.md) with the
values of published.json rounded as the page shows them (1 decimal for heights, 2 for pitches),
every PC online, the published alarms in #alarms and body[data-ready=true] set by a script
after "rendering". `python3 -m http.server` serves it inside the surface namespace and
browser/check.mjs --stub reads it back, so the namespaces, the daemons, `shieldpose log` in
the PC namespaces, Debian's Chromium and playwright-core are checked end to end without the
bridge and the face service.

Usage: stub_page.py --published published.json --out DIR
"""
import argparse
import html
import json
import os


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--published", required=True)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    pub = json.load(open(args.published))
    rows = []
    for sid, s in sorted(pub["supports"].items(), key=lambda kv: int(kv[0])):
        state = "alarm" if s["alarm"] else "ok"
        h, p = f"{s['height_mm']:.1f}", f"{s['pitch_deg']:.2f}"
        rows.append(f'<tr data-support-id="{sid}" data-pc="{html.escape(s["pc"])}" data-height-mm="{h}" '
                    f'data-pitch-deg="{p}" data-state="{state}"><td>{sid}</td><td>{html.escape(s["pc"])}</td>'
                    f'<td>{h} mm</td><td>{p}&deg;</td><td>{state}</td></tr>')
    pcs = "".join(f'<li data-pc-status="{html.escape(pc)}" data-online="true">{html.escape(pc)} online</li>'
                  for pc in pub["pcs"])
    alarms = "".join(f'<li data-alarm-rule="{a["rule"]}" data-support-id="{a["support"]}" data-pc="{a["pc"]}">'
                     f'{a["rule"]} support {a["support"]} ({a["pc"]})</li>' for a in pub["alarms"])
    page = f"""<!doctype html>
<html><head><meta charset="utf-8"><title>shieldpose face (test stub)</title>
<style>body{{font-family:sans-serif}} td{{padding:2px 10px}} [data-state=alarm]{{background:#fcc}}</style></head>
<body><h1>shieldpose face &mdash; static test stub (tests/face/stub_page.py)</h1>
<ul id="pcs">{pcs}</ul>
<table><tr><th>support</th><th>pc</th><th>height</th><th>pitch</th><th>state</th></tr>{"".join(rows)}</table>
<h2>alarms</h2><ul id="alarms">{alarms}</ul>
<script>setTimeout(() => {{ document.body.dataset.ready = "true"; }}, 200);</script>
</body></html>
"""
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "index.html"), "w") as f:
        f.write(page)
    print(f"wrote {os.path.join(args.out, 'index.html')}: {len(rows)} supports, {len(pub['alarms'])} alarms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
