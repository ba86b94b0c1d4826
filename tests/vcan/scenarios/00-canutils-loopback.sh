#!/bin/sh
# Classic CAN frames through vcan0 between real can-utils peers: what
# cansend writes, candump -L reads back byte for byte. Checks the VM's CAN
# stack (can, can-raw, can-dev, vcan) and can-utils themselves.
# shellcheck source-path=SCRIPTDIR
. "$(dirname "$0")/lib.sh"

# Canonical candump -L spelling: 3 hex digits for standard ids, 8 for
# extended ones, upper-case data. Covers empty, full and RTR frames and the
# id range limits of both formats.
cat >expected <<'FRAMES'
123#DEADBEEF
000#
7FF#0011223344556677
5A1#11
00000000#01
12345678#0102030405060708
1FFFFFFF#FF
123#R
FRAMES
n=$(line_count expected)

bg_start dump candump -L -n "$n" vcan0
wait_receivers vcan0 1

while read -r frame; do
    assert_ok cansend vcan0 "$frame"
done <expected

bg_wait dump
# -L lines are "(sec.usec) iface frame".
awk '{ print $2 }' dump.out | sort -u >ifaces
assert_eq vcan0 "$(cat ifaces)" "interface column"
awk '{ print $3 }' dump.out >got
assert_files_eq expected got "frames seen by candump"

# The kernel counted them too (vcan loops each sent frame back as received).
assert_eq "$n" "$(iface_stat vcan0 tx_packets)" "vcan0 tx_packets"
assert_eq "$n" "$(iface_stat vcan0 rx_packets)" "vcan0 rx_packets"
log "$n frames sent and received byte-exactly"
