#!/bin/sh
# vcan-timeout: 60
# CAN FD: a face layout whose groups are CAN FD frames (fd = true; otherwise
# the default ids, lengths and encoding) and a daemon with an FD socket on
# vcan1 (MTU 72). cansend's FD frames (`181##0...`) are decoded and solved:
# the published attitude equals shieldpose solve on their lengths. The same
# ids sent as classic frames are rejected (fd_mismatch) and change nothing.
# shellcheck source-path=SCRIPTDIR
. "$(dirname "$0")/lib.sh"
. "$(dirname "$0")/_sp.sh"

# The default layout (config/examples/face.toml) with fd = true per group.
group() { # NAME ID QUANTITY-PREFIX BITS FACTOR MAX UNIT SIGNALS...
    printf '[[group]]\nname = "%s"\nnodes = [1, 255]\nid = %s\nlength = 8\nfd = true\n' "$1" "$2"
    bits=$4 factor=$5 max=$6 unit=$7 start=0
    shift 7
    for q in "$@"; do
        printf '[[group.signal]]\nquantity = "%s"\nstart_bit = %d\nbits = %d\nfactor = %s\nmin = 0\nmax = %s\nunit = "%s"\n' \
            "$q" "$start" "$bits" "$factor" "$max" "$unit"
        start=$((start + bits))
    done
}
{
    group "front column lengths" 0x180 x 32 0.001 10000 mm column-length-fl column-length-fr
    group "rear column lengths" 0x280 x 32 0.001 10000 mm column-length-rl column-length-rr
    group "column pressures" 0x380 x 16 0.01 100 MPa column-pressure-fl column-pressure-fr column-pressure-rl column-pressure-rr
} >face-fd.toml

assert_eq 72 "$(cat /sys/class/net/vcan1/mtu)" "vcan1 mtu"
sp_config daemon.toml vcan1 1 true face-fd.toml
sp_start_daemon daemon daemon.toml
sp_start_log log log
csv=$(sp_csv log)

P=$(le16 2500)$(le16 2501)$(le16 2502)$(le16 2503)
# Classic frames for the FD ids first: rejected, nothing decoded.
assert_ok cansend vcan1 "181#$(le32 1500000)$(le32 1500000)"
assert_ok cansend vcan1 "281#$(le32 1500000)$(le32 1500000)"
# FD frames (flags 0, then with bit rate switch).
assert_ok cansend vcan1 "181##0$(le32 1612345)$(le32 1613579)"
assert_ok cansend vcan1 "281##1$(le32 1603210)$(le32 1602222)"
assert_ok cansend vcan1 "381##0$P"
FL=$(sp_col "$csv" s_rr_mm)
got_fd() { tail -n 1 "$csv" | awk -F, -v c="$FL" '{ d = $c - 1602.222; exit !(d < 1e-6 && d > -1e-6) }'; }
wait_for 10 "the FD frames' lengths in the log" got_fd
row=$(sp_select "$csv" s_fl_mm s_fr_mm s_rl_mm s_rr_mm s_front_mm s_rear_mm height_mm pitch_deg p_fl_mpa flags | tail -n 1)
log "published: fl,fr,rl,rr,front,rear,height,pitch,p_fl,flags = $row"
sp_select "$csv" s_fl_mm | grep -q '^1500' && fail "a classic frame's lengths were used"

{ echo front_mm,rear_mm; echo "1612.962,1602.716"; } >batch-in.csv
assert_ok shieldpose solve --batch batch-in.csv >batch-out.csv
echo "$row" | paste -d, - batch-out.csv | tail -n 1 >cmp.csv
tail -n 1 batch-out.csv >b.csv
echo "$row" | paste -d, - b.csv | awk -F, '
    function abs(x) { return x < 0 ? -x : x }
    { # row: 1-4 lengths, 5 front, 6 rear, 7 height, 8 pitch, 9 p_fl, 10 flags; then status,front,rear,height,pitch
      if ($11 != "converged") { print "solve: " $11; exit 1 }
      if (abs($5 - 1612.962) > 1e-9 || abs($6 - 1602.716) > 1e-9) { print "means " $5 " " $6; exit 1 }
      if (abs($7 - $14) > 1e-6 || abs($8 - $15) > 1e-6) { print "daemon " $7 " " $8 " solve " $14 " " $15; exit 1 }
      if (abs($9 - 25.0) > 1e-9) { print "p_fl " $9; exit 1 } }' || fail "FD attitude differs from solve"

bg_stop log
bg_stop daemon
summary=$(grep 'cycles,.*frames' daemon.err) || { bg_show daemon; fail "no summary from shieldposed"; }
log "daemon: ${summary#*shieldposed: }"
# "N frames (M rejected)", or since the kinds are listed "(M rejected: ..., fd mismatch K, ...)".
echo "$summary" | grep -qE ' 5 frames \(2 rejected(\)|:.* fd mismatch 2[,)])' || fail "expected 5 frames, 2 of them rejected (the classic ones)"
log "FD frames decoded and solved on vcan1; the 2 classic frames for FD ids rejected"
