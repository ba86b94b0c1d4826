#!/bin/sh
# ip link set vcan0 down / up inside the VM: sending fails while the link is
# down and works again once it is up. A CAN_RAW socket bound before the link
# went down (candump -D keeps running on ENETDOWN) receives again after up
# without being reopened: that is what the daemon's link-loss handling will
# rely on.
# shellcheck source-path=SCRIPTDIR
. "$(dirname "$0")/lib.sh"

bg_start dump candump -D -L -n 2 vcan0
wait_receivers vcan0 1
assert_ok cansend vcan0 "100#01"
wait_lines dump.out 1

assert_ok ip link set dev vcan0 down
wait_for 5 "vcan0 down" link_is_down vcan0
assert_fails cansend vcan0 "100#02"
assert_eq 1 "$(line_count dump.out)" "frames seen while down"

assert_ok ip link set dev vcan0 up
wait_for 5 "vcan0 up" link_is_up vcan0
assert_ok cansend vcan0 "100#03"
bg_wait dump
awk '{ print $3 }' dump.out >got
printf '100#01\n100#03\n' >expected
assert_files_eq expected got "frames seen across down/up"
log "cansend fails while vcan0 is down and works after up; candump survived"
