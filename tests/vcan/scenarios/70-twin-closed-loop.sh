#!/bin/sh
# Closed loop on vcan0: `shieldpose twin --interface vcan0 --realtime` simulates
# two supports (data/twin-closed-loop.toml: standing free at ~2305.9 mm /
# +0.68 deg) sending length and pressure frames; shieldposed reads vcan0 and
# publishes attitudes; `shieldpose control` (valve sink: socketcan vcan0) sends
# valve frames 0x480+n that the twin applies; shieldpose log captures the
# published attitudes. Targets: support 1 from control.toml (2300 mm / 0 deg),
# support 2 at run time with `shieldpose target` (2350 mm / +0.5 deg). Both
# published heights and pitches must come within the control's tolerance
# (1 mm / 0.05 deg) within REACH_S and stay there for HOLD_S; the scenario
# prints the time to reach, final and worst-while-holding errors.
#
# VM allowances: the daemon's deadline is relaxed to 8 ms (as in 20-alarms;
# nothing here checks deadlines), the control's to 50 ms (it only counts
# misses), and the twin's hydraulics are slow (4 mm/s, see the data file).
# vcan-timeout: 180
# shellcheck source-path=SCRIPTDIR
. "$(dirname "$0")/lib.sh"
. "$(dirname "$0")/_sp.sh"

TOL_H=1.0     # mm
TOL_P=0.05    # deg
REACH_S=90    # from the control loop's start
HOLD_S=8      # within tolerance without a break, both supports
T1_H=2300 T1_P=0
T2_H=2350 T2_P=0.5

# ---- twin, daemon, logger ---------------------------------------------------
bg_start twin shieldpose twin --scenario "$VCAN_DATA/twin-closed-loop.toml" --interface vcan0 --realtime --truth truth.csv
wait_receivers vcan0 1 "$SP_START_S"   # the twin reads valve frames
sp_config daemon.toml vcan0 1-2 false "" 8000.0
sp_start_daemon daemon daemon.toml
sp_start_log log log
csv=$(sp_csv log)
C_T=$(sp_col "$csv" t_s) C_SUP=$(sp_col "$csv" support) C_H=$(sp_col "$csv" height_mm) C_P=$(sp_col "$csv" pitch_deg) C_FL=$(sp_col "$csv" flags)

# last_row SUPPORT: "t height pitch flags" of the newest logged row of SUPPORT.
last_row() {
    awk -F, -v s="$1" -v t="$C_T" -v sp="$C_SUP" -v h="$C_H" -v p="$C_P" -v f="$C_FL" \
        'NR > 1 && $sp == s { r = $t " " $h " " $p " " $f } END { print r }' "$csv"
}
both_logged() { [ -n "$(last_row 1)" ] && [ -n "$(last_row 2)" ]; }
wait_for 20 "rows of both supports in the log" both_logged
log "start: support 1 $(last_row 1 | awk '{ printf "h %.3f mm pitch %.4f deg (%s)", $2, $3, $4 }'), support 2 $(last_row 2 | awk '{ printf "h %.3f mm pitch %.4f deg (%s)", $2, $3, $4 }')"

# ---- control loop -----------------------------------------------------------
cat >control.toml <<EOF
[cycle]
period_ms = 100
deadline_ms = 50
refresh_ms = 1000
[valves]
deadband_mm = 0.25
raise_rate_mm_s = 4
lower_rate_mm_s = 4
feedback = "measured"
[sink]
kind = "socketcan"
interface = "vcan0"
[[target]]
support = 1
height_mm = $T1_H
pitch_deg = $T1_P
EOF
t0=$(last_row 1 | cut -d' ' -f1)   # log time (unix s) when the loop starts
w0=$(now_s)
bg_start control shieldpose control --config control.toml
assert_ok shieldpose target --support 2 --height "$T2_H" --pitch "$T2_P" --wait 20
plain() { tr -d '\033' <"$1" | sed 's/\[[0-9;]*m//g'; }
# The config's target is counted in the start line, the run-time one logged.
targets_set() {
    plain control.err | grep -q 'control loop running.*targets=1' &&
        plain control.err | grep -q 'target set support=2 height_mm=2350'
}
if ! (wait_for 10 "the control loop to accept both targets" targets_set); then
    bg_show control
    fail "the control loop did not start with support 1's target and accept support 2's"
fi
log "control loop up, both targets set $(awk -v a="$w0" -v b="$(now_s)" 'BEGIN { printf "%.2f", b - a }') s after its start"

# progress: per support, over the rows logged since t0, the start of the
# current within-tolerance run (-1 if the newest row is outside), the first
# time it entered tolerance, the newest time, error and flags. Prints
# "s since first last dh dp flags" per support.
progress() {
    awk -F, -v t0="$t0" -v t="$C_T" -v sp="$C_SUP" -v h="$C_H" -v p="$C_P" -v f="$C_FL" \
        -v th="$T1_H $T2_H" -v tp="$T1_P $T2_P" -v eh="$TOL_H" -v ep="$TOL_P" '
        function abs(x) { return x < 0 ? -x : x }
        BEGIN { split(th, TH, " "); split(tp, TP, " "); for (s = 1; s <= 2; s++) { since[s] = -1; first[s] = -1 } }
        NR > 1 && $t + 0 >= t0 && ($sp == 1 || $sp == 2) {
            s = $sp; last[s] = $t; fl[s] = $f
            if ($h == "" || $p == "") { since[s] = -1; dh[s] = "nan"; dp[s] = "nan"; next }
            dh[s] = $h - TH[s]; dp[s] = $p - TP[s]
            ok = abs(dh[s]) < eh && abs(dp[s]) < ep && $f !~ /STALE|MISSING|CANNOT_CLOSE|NOT_CONVERGED/
            if (ok) { if (since[s] < 0) since[s] = $t; if (first[s] < 0) first[s] = $t } else since[s] = -1
        }
        END { for (s = 1; s <= 2; s++) printf "%d %.6f %.6f %.6f %s %s %s\n", s, since[s], first[s], last[s], dh[s], dp[s], (fl[s] == "" ? "-" : fl[s]) }' "$csv"
}
held() {
    sleep 1 # wait_for polls every 20 ms; a scan of the growing CSV costs more
    progress >progress.txt
    awk -v hold="$HOLD_S" '$2 < 0 || $4 - $2 < hold { bad = 1 } END { exit bad }' progress.txt
}
if ! (wait_for "$REACH_S" "both supports within ${TOL_H} mm / ${TOL_P} deg of their targets for ${HOLD_S} s" held); then
    echo "--- progress (support, in-band since, first in band, last t, dh mm, dp deg, flags; t0 $t0):"
    cat progress.txt
    echo "--- twin truth, last rows:"
    tail -n 4 truth.csv
    plain control.err | tail -n 20
    fail "the closed loop did not reach and hold its targets"
fi
wall=$(awk -v a="$w0" -v b="$(now_s)" 'BEGIN { printf "%.1f", b - a }')

# Worst error while holding: over each support's final in-band run.
worst() {
    awk -F, -v s="$1" -v from="$2" -v t="$C_T" -v sp="$C_SUP" -v h="$C_H" -v p="$C_P" -v th="$3" -v tp="$4" '
        function abs(x) { return x < 0 ? -x : x }
        NR > 1 && $sp == s && $t + 0 >= from { a = abs($h - th); b = abs($p - tp); if (a > mh) mh = a; if (b > mp) mp = b; n++ }
        END { printf "worst while holding %.3f mm %.4f deg over %d rows", mh, mp, n }' "$csv"
}
while read -r s since first last dh dp flags; do
    if [ "$s" = 1 ]; then th=$T1_H tp=$T1_P; else th=$T2_H tp=$T2_P; fi
    log "support $s -> $th mm / $tp deg: first within tolerance $(awk -v a="$first" -v b="$t0" 'BEGIN { printf "%.1f", a - b }') s after the loop's start, held since $(awk -v a="$since" -v b="$t0" 'BEGIN { printf "%.1f", a - b }') s; final error h $(printf '%+.3f' "$dh") mm pitch $(printf '%+.4f' "$dp") deg (flags $flags); $(worst "$s" "$since" "$th" "$tp")"
done <progress.txt
log "reached and held ${HOLD_S} s after $wall s of VM time"

bg_stop control
plain control.err | grep -iE 'stopp|cycles|deadline|frames' | tail -n 3 | sed 's/^/# control: /'
bg_stop log
bg_stop daemon
bg_stop twin
# (the twin's truth writer is buffered and the twin was killed: complete rows only)
awk -F, 'NR > 1 && NF == 23 { last[$2] = $0 } END { for (s in last) { split(last[s], r, ","); printf "# twin truth, support %s at t %s s: h_meas %s mm pitch_meas %s deg, valves %s/%s\n", s, r[1], r[7], r[8], r[19], r[20] } }' truth.csv | sort
