#!/bin/sh
# vcan-timeout: 120
# Hostile bus: for 10 s (after a 3 s warm-up flood, see below), three cangen
# floods fill vcan0 to a real bus's limit with random standard ids, random
# extended ids and random RTR frames,
# random lengths and payloads, beside valid periodic traffic of supports 1 and 2
# (cangen, fixed frames every 20 ms, default face layout). shieldposed runs
# as it would on a support PC ([realtime] SCHED_FIFO 50 + mlockall) and must:
# not crash; publish every cycle (the logger sees no gap); keep supports 1 and
# 2 fresh (no STALE/MISSING row) with attitudes equal to shieldpose solve on
# the lengths it published; count the garbage as rejected frames; keep its
# cycle work's p99 under the deadline (single misses are printed with their
# phases and cause, see below). Afterwards exactly 21 hand-made bad frames (7 unknown standard
# id, 2 unknown extended id, 5 wrong length, 4 out of range, 3 RTR) must add
# exactly 21 to the rejected count.
#
# Rows whose lengths differ from the valid traffic are possible and allowed:
# a random standard frame can hit 0x181/0x182/0x281/0x282 with length 8 and
# in-range values (~1e-6 per random frame); the daemon rightly uses it, the
# attitude is still checked against solve, and the count is printed.
#
# The deadline is the VM's, not the target's: under TCG emulation the
# daemon's cycle work is 10-50x slower than native, so the 2 ms default
# becomes DEADLINE_US below (see the printed work percentiles).
#
# The flood's rate is a bus's, not the emulator's: vcan has no bitrate, and
# cangen -g 0 sent as fast as the emulated CPU allowed (7 000-14 000 frames/s,
# varying with the host's speed), more than a classic CAN bus carries at the
# shipped 500 kbit/s (systemd/network/80-can0.network): this mix of random
# standard and extended data frames of 0-8 bytes and RTR frames averages ~85
# bits with stuffing, ~5 900 frames/s when the bus is full. Each flood sends
# bursts of FLOOD_BURST frames every FLOOD_GAP_MS, together at most 3 x 8 per
# 4 ms = 6 000 frames/s however fast the host (the sleeps only make it less);
# the rate reached is printed and must be at least FLOOD_MIN_FPS. The
# daemon's health mid-flood is read from one status view running throughout
# (starting a new one under the flood took longer than the flood on a slow
# host).
# shellcheck source-path=SCRIPTDIR
. "$(dirname "$0")/lib.sh"
. "$(dirname "$0")/_sp.sh"

DEADLINE_US=${DEADLINE_US:-10000.0}
FLOOD_S=10
WARMUP_S=${WARMUP_S:-3}
FLOOD_GAP_MS=${FLOOD_GAP_MS:-4}
FLOOD_BURST=${FLOOD_BURST:-8}
FLOOD_MIN_FPS=${FLOOD_MIN_FPS:-2500}
P25=$(le16 2500)$(le16 2500)$(le16 2500)$(le16 2500)
sender() { bg_start "$1" cangen vcan0 -g 20 -I "$2" -L 8 -D "$3"; }
sender f1 181 "$(le32 1600000)$(le32 1601000)"
sender r1 281 "$(le32 1590000)$(le32 1589000)"
sender p1 381 "$P25"
sender f2 182 "$(le32 1650000)$(le32 1651500)"
sender r2 282 "$(le32 1620000)$(le32 1619000)"
sender p2 382 "$P25"
# valid tuples (support fl fr rl rr, um)
printf '1 1600000 1601000 1590000 1589000\n2 1650000 1651500 1620000 1619000\n' >valid.txt

sp_config daemon.toml vcan0 1-2 false "" "$DEADLINE_US"
# mlockall pins the iceoryx2 segments: the attitude service's is ~17 MB per
# allowed subscriber (271 MB at the default max_subscribers = 16, more than
# the VM's /dev/shm: SIGBUS at start). Four subscribers are plenty here.
# The stall witness wakes every 5 ms: under TCG the emulated timer itself is
# often a few ms late, so a 1 ms witness read 22 s of "stall" in a 52 s run.
printf '[realtime]\nmlockall = true\nfifo_priority = 50\nstall_witness_us = 5000\n[ipc]\nmax_subscribers = 4\n' >>daemon.toml
sp_start_daemon daemon daemon.toml
grep -q 'fifo_priority: Some(50)' daemon.err || { bg_show daemon; fail "the daemon did not get SCHED_FIFO 50"; }
grep -q 'stall witness running' daemon.err || { bg_show daemon; fail "the daemon's stall witness did not start"; }
sp_start_log log log
csv=$(sp_csv log)

bg_start view shieldpose status --refresh-ms 500
view_daemon_line() { tr -d '\033' <view.out | sed 's/\[[0-9;]*[A-Za-z]//g' | grep '^daemon ' | tail -n 1; }
wait_for 20 "the status view to show daemon statistics" sh -c "tr -d '\033' <view.out | grep -q 'daemon '"
flood() { _n=$1; shift; bg_start "$_n" cangen vcan0 -g "$FLOOD_GAP_MS" -c "$FLOOD_BURST" -i "$@"; }
flood_start() {
    flood flood_std -I r -L r -D r
    flood flood_ext -e -I r -L r -D r
    flood flood_rtr -R -I r -L r
}
flood_stop() { for f in flood_std flood_ext flood_rtr; do bg_alive "$f" || { bg_show "$f"; fail "$f stopped early"; }; bg_stop "$f"; done; }
# A warm-up flood of WARMUP_S first. Under TCG one cycle about 1 s into a daemon's first flood
# took 6-15 ms inside the engine's write_face (pure computation, no system call; ~0.06 ms
# natively and in every other cycle here), in 4 of 5 runs, never in a second flood of the same
# daemon (measured with a 3 ms deadline and each miss's phase split): a one-off cost, most
# likely the emulator translating code paths that only garbage reaches the first time they
# run, not a cost of the work. The flood measured is the one after it.
flood_start
sleep "$WARMUP_S"
flood_stop
sleep 1
misses0=$(sp_stat "deadline misses")
log "after the warm-up flood: $(sp_stats_line)"
rx0=$(iface_stat vcan0 rx_packets)
t0=$(now_s)
flood_start
# The flood's duration (a deliberate fixed time, not a settle wait); the
# daemon's health is sampled half-way.
sleep $((FLOOD_S / 2))
bg_alive daemon || { bg_show daemon; fail "shieldposed died during the flood"; }
mid=$(view_daemon_line)
log "mid-flood: $mid"
rest=$(awk -v a="$t0" -v b="$(now_s)" -v d="$FLOOD_S" 'BEGIN { r = a + d - b; printf "%.2f", (r > 0 ? r : 0) }')
log "flood: sampled at $(awk -v a="$t0" -v b="$(now_s)" 'BEGIN { printf "%.1f", b - a }') s, sleeping $rest s more"
sleep "$rest"
flood_stop
t1=$(now_s)
rx=$(($(iface_stat vcan0 rx_packets) - rx0))
fps=$(awk -v n="$rx" -v a="$t0" -v b="$t1" 'BEGIN { printf "%.0f", n / (b - a) }')
log "flood: $rx frames on vcan0 in $(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.1f", b - a }') s ($fps frames/s, valid traffic ~300 frames/s of it)"
[ "$fps" -ge "$FLOOD_MIN_FPS" ] || fail "the flood reached only $fps frames/s (at least $FLOOD_MIN_FPS wanted)"
bg_stop view
bg_alive daemon || { bg_show daemon; fail "shieldposed died during the flood"; }

# A statistics interval entirely after the flood: every flood frame was
# ingested before it.
quiet() { _sp_has_stats && awk '{ exit !($2 + 0 < 1000) }' status.last; }
wait_for 10 "a statistics interval without the flood (frames/s < 1000)" quiet
after=$(cat status.last)
log "after the flood: $after"
rej1=$(echo "$after" | awk '{ i = index($0, "rejected frames "); split(substr($0, i + 16), w, " "); print w[1] + 0 }')
[ "$rej1" -gt 1000 ] || fail "only $rej1 frames counted as rejected after $rx flood frames"

# Exactly 21 bad frames by hand.
i=0; while [ $i -lt 7 ]; do cansend vcan0 7F0#0102030405060708 || fail cansend; i=$((i + 1)); done
i=0; while [ $i -lt 2 ]; do cansend vcan0 1ABCDE01#01 || fail cansend; i=$((i + 1)); done
i=0; while [ $i -lt 5 ]; do cansend vcan0 181#010203 || fail cansend; i=$((i + 1)); done
i=0; while [ $i -lt 4 ]; do cansend vcan0 182#FFFFFFFFFFFFFFFF || fail cansend; i=$((i + 1)); done
i=0; while [ $i -lt 3 ]; do cansend vcan0 181#R || fail cansend; i=$((i + 1)); done
want=$((rej1 + 21))
counted() { _sp_has_stats && grep -q "rejected frames $want " status.last; }
wait_for 10 "rejected frames to reach $want ($rej1 + 21)" counted

bg_stop log
bg_stop daemon 10
grep -q 'logger stopped' log.err || { bg_show log; fail "the logger did not stop cleanly"; }
summary=$(grep 'cycles,.*frames' daemon.err) || { bg_show daemon; fail "no summary from shieldposed (crashed?)"; }
log "daemon: ${summary#*shieldposed: }"
tr -d '\033' <log.err | sed 's/\[[0-9;]*m//g' | grep 'logger stopped' | sed 's/^.*logger stopped/# logger stopped:/'
final_rej=$(echo "$summary" | sed -n 's/.*frames (\([0-9]*\) rejected[:)].*/\1/p')
assert_eq "$want" "$final_rej" "rejected frames at exit"
misses=$(echo "$summary" | sed -n 's/.* \([0-9]*\) deadline misses.*/\1/p')
stalled=$(echo "$summary" | sed -n 's/.*deadline misses (\([0-9]*\) in platform stalls.*/\1/p')
case "$stalled" in '' | *[!0-9]*) fail "no platform-stall count in the daemon's summary" ;; esac
conn=$(echo "$summary" | sed -n 's/.* \([0-9]*\) in connection upkeep.*/\1/p')
case "$conn" in '' | *[!0-9]*) fail "no connection-upkeep count in the daemon's summary" ;; esac
# The deadline is asserted on the cycle work's p99 over the whole run, from the daemon's own
# histogram (~3 000 cycles, 1 300 of them under the floods, which hold the tail: the p99 of
# ~100 cycles in the quiet interval before the floods was 0.5-1.5 ms, mid-flood 1.1-2.1 ms);
# it must stay under DEADLINE_US (the mid-flood interval's is printed). Single misses are
# printed with their phases and their explanation (a stall the witness saw; the connection
# upkeep for a subscriber coming or going, up to 0.26 ms natively and 10-50 times that here),
# not asserted on: under TCG, 3 of 11 runs had one cycle of 10-15 ms that neither explained
# (pure computation in write_face in the two before the warm-up flood was added, a 9.6 ms
# drain of 50 frames in one after), a cost of the emulator that no witness inside the guest
# can tell from work. Zero misses at 100 Hz over 10 000 cycles is measured natively, by
# shieldposed-bench's paced run.
grep 'deadline missed' daemon.err | tr -d '\033' | sed 's/\[[0-9;]*m//g; s/^/# /' | head -n 20
case "$misses0" in '' | *[!0-9]*) misses0=0 ;; esac
log "deadline misses: $misses in all, $stalled of them in platform stalls the witness saw, $conn in connection upkeep, $misses0 before the measured flood"
p99_of() { echo "$1" | sed -n 's/.*work p50 [0-9.]* us p99 \([0-9.]*\) us.*/\1/p'; }
mid_p99=$(p99_of "$mid")
run_p99=$(p99_of "$(echo "$summary" | sed 's/cycle work/work/')")
case "$mid_p99$run_p99" in '' | *[!0-9.]*) fail "no cycle-work p99 in the status view ($mid) or the summary" ;; esac
awk -v r="$run_p99" -v d="$DEADLINE_US" 'BEGIN { exit !(r + 0 < d + 0) }' ||
    fail "cycle work p99 over the whole run $run_p99 us, over the $DEADLINE_US us deadline (mid-flood interval: $mid_p99 us)"
log "cycle work p99 over the whole run $run_p99 us (mid-flood interval $mid_p99 us): under the $DEADLINE_US us deadline"
tr -d '\033' <log.err | sed 's/\[[0-9;]*m//g' | grep -q 'logger stopped.*lost=0 gaps=0' ||
    fail "the logger saw lost samples or cycle gaps"

# Supports 1 and 2: fresh throughout, attitudes equal solve.
sp_select "$csv" support s_fl_mm s_fr_mm s_rl_mm s_rr_mm height_mm pitch_deg flags >rows.csv
awk -F, '$8 ~ /STALE|MISSING/ { n++; if (n < 5) print "  " $0 } END { exit n > 0 }' rows.csv ||
    fail "rows of supports 1/2 flagged STALE or MISSING (above)"
awk -F, 'function um(x) { return int(x * 1000 + 0.5) }
    { k = $1 " " um($2) " " um($3) " " um($4) " " um($5) " " $6 " " $7; if (!(k in s)) { s[k] = 1; print k } }' rows.csv >published.txt
{ echo "front_mm,rear_mm"; awk '{ printf "%.4f,%.4f\n", ($2 + $3) / 2000, ($4 + $5) / 2000 }' published.txt; } >batch-in.csv
shieldpose solve --batch batch-in.csv >batch-out.csv 2>batch.err || true
tail -n +2 batch-out.csv | paste -d' ' published.txt - | awk '
    function abs(x) { return x < 0 ? -x : x }
    { split($8, b, ","); if (b[1] != "converged" && $6 == "") next
      if (abs($6 - b[4]) > 1e-6 || abs($7 - b[5]) > 1e-6) { print "  daemon " $0; bad = 1 } }
    END { exit bad }' || fail "attitudes differ from shieldpose solve (above)"
others=$(cut -d' ' -f1-5 published.txt | sort -u | grep -v -x -F -f valid.txt | wc -l)
log "$(line_count rows.csv) rows of supports 1/2, none stale; $(line_count published.txt) distinct attitudes, all equal to solve; $others length set(s) from random frames that hit a valid id with in-range values"
