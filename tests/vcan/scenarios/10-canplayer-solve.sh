#!/bin/sh
# Real can-utils as the sensor side: canplayer replays data/solve-replay.log
# (30 steps of 2 supports, 100 ms apart, default face layout) on vcan0 and
# cansend injects one more step per support by hand. shieldposed reads vcan0;
# shieldpose log captures what it publishes (CSV). Every published length set
# is checked against `shieldpose solve --batch` (forward) on the group means of
# the frames that were sent: height and pitch agree to 1e-6 (mm, deg), every
# sent step was published, and nothing else was (bar the transitional row
# where a cycle fell between a step's front and rear frame, which must be made
# of sent values and is checked the same way).
#
# Tolerance: the log writes each f64 in its shortest round-trip form (bit for
# bit what was published); solve --batch prints 12 decimals (5e-13 rounding)
# and parses the means from decimal text, which may differ from the daemon's
# 0.5 * (fl * 0.001 + fr * 0.001) by an ulp (~2e-13 mm): both sides agree to
# ~1e-9 or better, so 1e-6 is a bound with room, not a fudge.
# vcan-timeout: 90
# shellcheck source-path=SCRIPTDIR
. "$(dirname "$0")/lib.sh"
. "$(dirname "$0")/_sp.sh"

REPLAY=$VCAN_DATA/solve-replay.log
TOL=0.000001

sp_config daemon.toml vcan0 1-2
sp_start_daemon daemon daemon.toml
sp_start_log log log

t0=$(now_s)
assert_ok canplayer -I "$REPLAY"
t1=$(now_s)
log "canplayer replayed $(line_count "$REPLAY") frames in $(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.2f", b - a }') s (recorded span 2.9 s)"

# One more step per support by hand, 0.2 s apart (cansend has no pacing; the
# wait is for the daemon to have published the front frame's value).
: >sent-by-hand.log
hand_step() { # SUPPORT FL FR RL RR (micrometres)
    f=$(printf '%03X#%s%s' $((0x180 + $1)) "$(le32 "$2")" "$(le32 "$3")")
    r=$(printf '%03X#%s%s' $((0x280 + $1)) "$(le32 "$4")" "$(le32 "$5")")
    assert_ok cansend vcan0 "$f"
    assert_ok cansend vcan0 "$r"
    printf '(0.0) vcan0 %s\n(0.0) vcan0 %s\n' "$f" "$r" >>sent-by-hand.log
}
hand_step 1 1712345 1713579 1731234 1730001
hand_step 2 1654321 1655555 1688888 1687654

# Wait until the log has flushed rows with the hand-sent rear lengths of both
# supports (the logger flushes every second).
csv=$(sp_csv log)
RL=$(sp_col "$csv" s_rl_mm) SUP=$(sp_col "$csv" support)
logged_hand() {
    awk -F, -v rl="$RL" -v sup="$SUP" 'function near(x, y) { return x - y < 1e-6 && y - x < 1e-6 }
        $sup == 1 && near($rl, 1731.234) { a = 1 } $sup == 2 && near($rl, 1688.888) { b = 1 } END { exit !(a && b) }' "$csv"
}
if ! (wait_for 10 "the hand-sent lengths in the log" logged_hand); then
    echo "--- last rows of $csv (support, s_fl_mm .. s_rr_mm, flags):"
    sp_select "$csv" cycle support s_fl_mm s_fr_mm s_rl_mm s_rr_mm flags | tail -n 6
    fail "the daemon never published the lengths sent with cansend"
fi
bg_stop log
bg_stop daemon
grep -q 'logger stopped' log.err || { bg_show log; fail "the logger did not stop cleanly"; }

# ---- what was sent: the length tuple of each support after each rear frame,
# and every front / rear pair (for transitional rows) ----------------------
cat "$REPLAY" sent-by-hand.log | awk '
    function hex(s,  i, v) { v = 0; for (i = 1; i <= length(s); i++) v = v * 16 + index("0123456789ABCDEF", substr(s, i, 1)) - 1; return v }
    function u32(d, o) { return hex(substr(d, o + 7, 2) substr(d, o + 5, 2) substr(d, o + 3, 2) substr(d, o + 1, 2)) }
    { split($3, f, "#"); id = hex(f[1]); d = f[2]
      if (id > 384 && id < 640) { n = id - 384; front[n] = u32(d, 0) " " u32(d, 8); print "F", n, front[n] }
      else if (id > 640 && id < 896) { n = id - 640; print "R", n, u32(d, 0), u32(d, 8); print "S", n, front[n], u32(d, 0), u32(d, 8) } }' >sent.txt
grep '^S ' sent.txt | cut -d' ' -f2- >expected-steps.txt
log "sent $(line_count expected-steps.txt) length steps (replay + cansend) for supports 1 and 2"

# ---- what was published ----------------------------------------------------
sp_select "$csv" support s_fl_mm s_fr_mm s_rl_mm s_rr_mm s_front_mm s_rear_mm height_mm pitch_deg flags >rows.csv
log "log: $(line_count rows.csv) rows in $(basename "$csv")"
# Rows with all four lengths; lengths as integer micrometres (the key), the
# rounding residual and the mean's deviation from the sent means checked here.
awk -F, -v tol=1e-9 '
    function um(x) { return int(x * 1000 + 0.5) }
    function abs(x) { return x < 0 ? -x : x }
    $2 == "" || $3 == "" || $4 == "" || $5 == "" { partial++; if ($10 !~ /MISSING/) bad = bad "\n  row without all lengths not flagged MISSING: " $0; next }
    { for (i = 2; i <= 5; i++) { u[i] = um($i); if (abs($i * 1000 - u[i]) > 1e-6) bad = bad "\n  length not a whole micrometre: " $0 }
      ef = (u[2] + u[3]) / 2000; er = (u[4] + u[5]) / 2000
      if (abs($6 - ef) > tol || abs($7 - er) > tol) bad = bad "\n  group mean differs from the lengths: " $0
      if ($8 == "" || $9 == "") bad = bad "\n  no attitude for a complete length set: " $0
      key = $1 " " u[2] " " u[3] " " u[4] " " u[5]
      if (!(key SUBSEP $8 SUBSEP $9 in seen)) { seen[key SUBSEP $8 SUBSEP $9] = 1; print key, $8, $9 } }
    END { printf "# %d rows before all lengths had arrived (flagged MISSING)\n", partial > "/dev/stderr"
          if (bad != "") { print "FAIL:" bad > "/dev/stderr"; exit 1 } }' rows.csv >published.txt ||
    fail "published rows inconsistent with their own lengths"
log "published: $(line_count published.txt) distinct (length set, attitude) pairs"

# ---- every published length set against solve --batch ---------------------
{
    echo "front_mm,rear_mm"
    awk '{ printf "%.4f,%.4f\n", ($2 + $3) / 2000, ($4 + $5) / 2000 }' published.txt
} >batch-in.csv
shieldpose solve --batch batch-in.csv >batch-out.csv 2>batch.err || { cat batch.err; fail "solve --batch failed"; }
[ "$(line_count batch-out.csv)" -eq "$(line_count batch-in.csv)" ] || fail "solve --batch: $(line_count batch-out.csv) lines for $(line_count batch-in.csv)"
tail -n +2 batch-out.csv | paste -d' ' published.txt - | awk -v tol="$TOL" '
    function abs(x) { return x < 0 ? -x : x }
    { split($8, b, ",")   # status,front,rear,height,pitch,...
      dh = abs($6 - b[4]); dp = abs($7 - b[5])
      if (dh > mh) mh = dh; if (dp > mp) mp = dp
      if (b[1] != "converged") bad = bad "\n  batch status " b[1] " for " $0
      if (dh > tol || dp > tol) bad = bad sprintf("\n  support %s lengths %s %s %s %s: daemon height %s pitch %s, solve %s %s", $1, $2, $3, $4, $5, $6, $7, b[4], b[5]) }
    END { printf "# solve --batch vs daemon over %d length sets: max |dheight| %.3g mm, max |dpitch| %.3g deg (tolerance %g)\n", NR, mh, mp, tol
          if (bad != "") { print "FAIL: daemon and solve disagree:" bad; exit 1 } }' ||
    fail "attitudes differ from shieldpose solve"

# ---- coverage: every sent step published, nothing unsent published ---------
cut -d' ' -f1-5 published.txt | sort -u >published-keys.txt
sort -u expected-steps.txt >expected-keys.txt
missing=$(comm -23 expected-keys.txt published-keys.txt)
[ -z "$missing" ] || fail "sent length steps never published (support fl fr rl rr, um):
$missing"
# Others must be transitional: a sent front pair with a sent rear pair.
comm -13 expected-keys.txt published-keys.txt >transitional.txt
awk 'NR == FNR { if ($1 == "F") f[$2 " " $3 " " $4] = 1; if ($1 == "R") r[$2 " " $3 " " $4] = 1; next }
     !(($1 " " $2 " " $3) in f) || !(($1 " " $4 " " $5) in r) { print "  " $0; bad = 1 }
     END { exit bad }' sent.txt transitional.txt ||
    fail "published length sets made of values never sent (above)"
log "all $(line_count expected-keys.txt) sent steps published; $(line_count transitional.txt) transitional set(s) (front of one step, rear of the previous), all of sent values"
