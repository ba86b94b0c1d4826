#!/usr/bin/env python3
"""Cross-checks shieldpose's CAN decoder against cantools, the usual DBC peer.

cantools encodes frames from two DBC files and decodes them again:

- config/examples/shieldpose.dbc, the default face layout (all 255 nodes),
- adapters/tests/data/crosscheck.dbc, awkward signals the default layout
  lacks: odd start bits, Motorola byte order, signed, offsets, IEEE float32
  and float64 (SIG_VALTYPE_), a 29-bit id, a 64-byte CAN FD frame
  (VFrameFormat).

Raw values are drawn (seeded, so the output is reproducible) across each
signal's full bit width, plus the boundaries of its declared range and
just beyond, so both good and out-of-range values are covered. Each case is
one line of crosscheck_frames.tsv:

    dbc <TAB> candump -l line <TAB> message <TAB> name=repr(physical):ok|out;...

`physical` is cantools' decoded value (Python's repr round-trips exactly);
`out` marks values outside [minimum, maximum] by the rule the Rust decoder
documents (a millionth of one raw step of tolerance for integer signals,
none for floats, NaN always out). adapters/tests/cantools_crosscheck.rs
decodes every line with shieldpose_adapters and requires bit-exact
agreement, and encodes the values back and requires cantools' bytes.

Usage:
    python3 cantools_crosscheck.py            # rewrite crosscheck_frames.tsv
    python3 cantools_crosscheck.py --check    # fail if the file is stale, then
                                              # run the Rust side (cargo test)
Needs `pip install cantools` (checked with cantools 45.1).
"""

import math
import pathlib
import random
import subprocess
import sys

import cantools

HERE = pathlib.Path(__file__).resolve().parent
REPO = HERE.parents[2]
OUTPUT = HERE / "crosscheck_frames.tsv"
DBCS = {
    "shieldpose": REPO / "config" / "examples" / "shieldpose.dbc",
    "crosscheck": HERE / "crosscheck.dbc",
}
SHIELDPOSE_NODES = [1, 2, 42, 128, 254, 255]
CASES_PER_MESSAGE = 12
FLOAT_VALUES = [0.0, 12.5, -999.75, 1000.0, -1000.0, 1000.5, 1e30, -1e-30,
                math.inf, -math.inf, math.nan]


def raw_bounds(signal):
    if signal.is_signed:
        return -(1 << (signal.length - 1)), (1 << (signal.length - 1)) - 1
    return 0, (1 << signal.length) - 1


def interesting_raws(signal, rng):
    """Random raws across the width, the range ends and one step past them."""
    low, high = raw_bounds(signal)
    raws = [low, high]
    for bound in (signal.minimum, signal.maximum):
        if bound is not None:
            step = round((bound - signal.offset) / signal.scale)
            raws += [step - 1, step, step + 1]
    raws += [rng.randint(low, high) for _ in range(CASES_PER_MESSAGE)]
    return [min(max(raw, low), high) for raw in raws]


def out_of_range(signal, physical):
    if isinstance(physical, float) and math.isnan(physical):
        return True
    tolerance = 0.0 if signal.is_float else abs(signal.scale) * 1e-6
    if signal.minimum is not None and physical < signal.minimum - tolerance:
        return True
    if signal.maximum is not None and physical > signal.maximum + tolerance:
        return True
    return False


def candump_line(index, message, data):
    seconds, micros = 1_700_000_000 + index // 1000, (index % 1000) * 1000
    if message.is_extended_frame:
        ident = f"{message.frame_id:08X}"
    else:
        ident = f"{message.frame_id:03X}"
    separator = "##0" if message.is_fd else "#"
    return f"({seconds}.{micros:06d}) can0 {ident}{separator}{data.hex().upper()}"


def cases_for(name, database, rng):
    messages = database.messages
    if name == "shieldpose":
        wanted = {f"SC{node:03d}" for node in SHIELDPOSE_NODES}
        messages = [m for m in messages if m.name.split("_")[0] in wanted]
    for message in messages:
        columns = []
        for signal in message.signals:
            if signal.is_float:
                values = list(FLOAT_VALUES)
                rng.shuffle(values)
            else:
                values = interesting_raws(signal, rng)
            columns.append(values)
        count = max(len(values) for values in columns)
        for case in range(count):
            raw = {
                signal.name: values[case % len(values)]
                for signal, values in zip(message.signals, columns)
            }
            data = message.encode(raw, scaling=False, strict=False, padding=False)
            decoded = message.decode(data, decode_choices=False)
            fields = []
            for signal in message.signals:
                physical = float(decoded[signal.name])
                flag = "out" if out_of_range(signal, physical) else "ok"
                fields.append(f"{signal.name}={physical!r}:{flag}")
            yield message, data, ";".join(fields)


def render():
    rng = random.Random(20240601)
    lines = []
    for name, path in DBCS.items():
        database = cantools.database.load_file(str(path))
        for message, data, fields in cases_for(name, database, rng):
            line = candump_line(len(lines), message, data)
            lines.append(f"{name}\t{line}\t{message.name}\t{fields}")
    return "\n".join(lines) + "\n"


def main():
    text = render()
    if "--check" in sys.argv[1:]:
        if OUTPUT.read_text() != text:
            sys.exit(f"{OUTPUT} is stale: run {sys.argv[0]} without --check and commit it")
        subprocess.run(
            ["cargo", "test", "-p", "shieldpose-adapters", "--test", "cantools_crosscheck"],
            cwd=REPO, check=True,
        )
        print("cantools cross-check: fixture current, Rust decoder agrees")
    else:
        OUTPUT.write_text(text)
        print(f"wrote {text.count(chr(10))} cases to {OUTPUT}")


if __name__ == "__main__":
    main()
