#!/bin/sh
# CAN FD through vcan1 (MTU 72): 64-byte frames pass byte-exactly; vcan0,
# with the classic MTU of 16, refuses them.
# shellcheck source-path=SCRIPTDIR
. "$(dirname "$0")/lib.sh"

assert_eq 72 "$(cat /sys/class/net/vcan1/mtu)" "vcan1 MTU"
assert_eq 16 "$(cat /sys/class/net/vcan0/mtu)" "vcan0 MTU"

# 64 payload bytes 00..3F.
p64=$(awk 'BEGIN { for (i = 0; i < 64; i++) printf "%02X", i }')
# 12 bytes (a length with no classic DLC) and a 24-byte frame without BRS.
p12=A0A1A2A3A4A5A6A7A8A9AAAB
p24=$(awk 'BEGIN { for (i = 0; i < 24; i++) printf "%02X", 255 - i }')
# "<id>##<flags><data>": flags 1 = CANFD_BRS, 2 = CANFD_ESI.
cat >sent <<FRAMES
123##1$p64
1FFFFFFF##1$p64
456##0$p24
00000001##1$p12
7FF##3
123#1122334455667788
FRAMES
# Since Linux 6.0 the kernel marks every CAN FD frame it passes on with
# CANFD_FDF (flags 4), so the receiver sees the sent flags plus 4. The
# classic frame on the FD link stays classic.
cat >expected <<FRAMES
123##5$p64
1FFFFFFF##5$p64
456##4$p24
00000001##5$p12
7FF##7
123#1122334455667788
FRAMES
n=$(line_count sent)

bg_start fd candump -L -n "$n" vcan1
wait_receivers vcan1 1
while read -r frame; do
    assert_ok cansend vcan1 "$frame"
done <sent
bg_wait fd
awk '{ print $3 }' fd.out >got
assert_files_eq expected got "CAN FD frames seen by candump on vcan1"

# vcan0 is not FD-capable: cansend must refuse, and nothing may reach the
# bus. A classic marker frame sent afterwards must be the first thing seen.
bg_start classic candump -L -n 1 vcan0
wait_receivers vcan0 1
assert_fails cansend vcan0 "123##1$p64"
assert_fails cansend vcan0 "123##1$p12"
assert_ok cansend vcan0 "321#CAFE"
bg_wait classic
assert_eq "321#CAFE" "$(awk '{ print $3 }' classic.out)" "first frame on vcan0"
assert_eq 1 "$(iface_stat vcan0 tx_packets)" "vcan0 tx_packets"
log "FD frames pass on vcan1 and are refused on vcan0"
