#!/usr/bin/env python3
"""One line from `shieldpose face-probe`'s JSON output (tests/face/run.sh):
connected=<true|false|unknown> samples=<n> keys=<key,...> [error=<text>]"""
import json
import sys

try:
    with open(sys.argv[1]) as f:
        d = json.loads(f.read().strip().splitlines()[-1])
except Exception as e:  # no output at all is reported, not raised
    print(f"connected=unknown samples=0 keys= (no JSON: {e})")
    sys.exit(0)
received = d.get("received") or {}
line = f"connected={str(d.get('connected')).lower()} samples={sum(received.values())} keys={','.join(sorted(received))}"
if d.get("error"):
    line += f" error={d['error']}"
print(line)
