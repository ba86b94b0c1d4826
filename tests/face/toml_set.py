#!/usr/bin/env python3
"""Per-test configs from the documented examples: copy a TOML file, setting some keys.

    toml_set.py EXAMPLE.toml OUT.toml section.key=VALUE ...

VALUE is TOML text (`'"pc1"'`, `'["quic/10.77.1.1:7447"]'`, `10.0`). The key's line in its
section (`[section]`; `key` alone for the top level) is replaced, also when it is commented out
in the example (`# key = ...`); a key the section does not mention is added at the section's
end, and a section the file does not have is appended. The result is read back with tomllib and
every set key checked, so a test config can never silently differ from what was asked.
"""
import re
import sys
import tomllib


def main() -> int:
    if len(sys.argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    src, dst, sets = sys.argv[1], sys.argv[2], sys.argv[3:]
    lines = open(src).read().splitlines()
    for spec in sets:
        path, _, value = spec.partition("=")
        section, _, key = path.rpartition(".")
        header = re.compile(r"^\s*\[\s*([^\]\[]+?)\s*\]\s*(#.*)?$")
        keyline = re.compile(r"^\s*#?\s*" + re.escape(key) + r"\s*=")
        current, start, end, hit = "", 0 if section == "" else None, None, None
        for i, line in enumerate(lines):
            m = header.match(line)
            if m:
                if current == section and start is not None and end is None:
                    end = i
                current = m.group(1)
                if current == section:
                    start = i + 1
                continue
            if current == section and hit is None and keyline.match(line):
                hit = i
        if start is not None and end is None:
            end = len(lines)
        new = f"{key} = {value}"
        if hit is not None:
            lines[hit] = new + "                  # set by tests/face/run.sh"
        elif start is not None:
            lines.insert(end, new)
        else:
            lines += ["", f"[{section}]", new]
    text = "\n".join(lines) + "\n"
    doc = tomllib.loads(text)
    for spec in sets:
        path, _, value = spec.partition("=")
        node = doc
        for part in path.split("."):
            node = node[part]
        want = tomllib.loads(f"v = {value}")["v"]
        if node != want:
            raise SystemExit(f"toml_set.py: {path} is {node!r} in {dst}, wanted {want!r}")
    with open(dst, "w") as f:
        f.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
