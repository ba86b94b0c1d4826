#!/usr/bin/env python3
"""Writes shieldpose.dbc: the default face layout as a DBC file.

For support controller node n (1..=255, transmitter SCnnn):
  0x180+n SCnnn_LengthsFront  ColumnLength_FL, ColumnLength_FR  u32 LE, 0.001 mm (um)
  0x280+n SCnnn_LengthsRear   ColumnLength_RL, ColumnLength_RR  u32 LE, 0.001 mm (um)
  0x380+n SCnnn_Pressures     ColumnPressure_FL..RR             u16 LE, 0.01 MPa

The same layout is built in code (shieldpose_adapters::layout) and written
as TOML (face.toml); adapters/tests/cantools_crosscheck.rs checks all three
against frames encoded by cantools. Usage: python3 gen_shieldpose_dbc.py
[OUTPUT], default shieldpose.dbc next to this script. Pure standard library.
"""

import pathlib
import sys

FIRST_NODE, LAST_NODE = 1, 255
RECEIVER = "Shieldposed"

# (id base, message suffix, signals: (name, start bit, bits, factor, max, unit))
MESSAGES = [
    (0x180, "LengthsFront", [
        ("ColumnLength_FL", 0, 32, "0.001", "10000", "mm"),
        ("ColumnLength_FR", 32, 32, "0.001", "10000", "mm"),
    ]),
    (0x280, "LengthsRear", [
        ("ColumnLength_RL", 0, 32, "0.001", "10000", "mm"),
        ("ColumnLength_RR", 32, 32, "0.001", "10000", "mm"),
    ]),
    (0x380, "Pressures", [
        ("ColumnPressure_FL", 0, 16, "0.01", "100", "MPa"),
        ("ColumnPressure_FR", 16, 16, "0.01", "100", "MPa"),
        ("ColumnPressure_RL", 32, 16, "0.01", "100", "MPa"),
        ("ColumnPressure_RR", 48, 16, "0.01", "100", "MPa"),
    ]),
]

COMMENTS = {
    "ColumnLength": "Column length pin to pin; raw micrometres. Values above 10 m are sensor fault codes.",
    "ColumnPressure": "Piston-side column pressure; raw 0.01 MPa. Values above 100 MPa are fault codes.",
}


def node_name(node: int) -> str:
    return f"SC{node:03d}"


def render() -> str:
    nodes = [node_name(n) for n in range(FIRST_NODE, LAST_NODE + 1)]
    out = [
        'VERSION "shieldpose face layout 1"',
        "",
        "NS_ :",
        "\tCM_",
        "\tBA_DEF_",
        "\tBA_",
        "",
        "BS_:",
        "",
        "BU_: " + " ".join(nodes + [RECEIVER]),
        "",
    ]
    for node in range(FIRST_NODE, LAST_NODE + 1):
        for base, suffix, signals in MESSAGES:
            out.append(f"BO_ {base + node} {node_name(node)}_{suffix}: 8 {node_name(node)}")
            for name, start, bits, factor, maximum, unit in signals:
                out.append(
                    f' SG_ {name} : {start}|{bits}@1+ ({factor},0) [0|{maximum}] "{unit}" {RECEIVER}'
                )
            out.append("")
    out.append('CM_ "Default shieldpose face layout: three frames per support controller node.";')
    for base, suffix, signals in MESSAGES:
        for name, *_ in signals:
            prefix = name.split("_")[0]
            node = FIRST_NODE
            out.append(f'CM_ SG_ {base + node} {name} "{COMMENTS[prefix]}";')
    out.append("")
    return "\n".join(out)


def main() -> None:
    target = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else pathlib.Path(__file__).with_name("shieldpose.dbc")
    target.write_text(render(), encoding="ascii")


if __name__ == "__main__":
    main()
