#!/bin/sh
# vcan-timeout: 90
# Link loss: with support 1's frames flowing (cangen, 20 ms), `ip link set
# vcan0 down` and, a while later, `up`. shieldposed must notice and say so
# (a warning on stderr), flag the support STALE while no frame arrives, and
# publish fresh attitudes again after up: without a restart (same PID) and
# without missing a cycle (the logger, subscribed throughout, sees no gap).
# The senders are restarted after up (cangen ends on ENETDOWN) with other
# lengths, so "fresh" means the new values, solved.
# shellcheck source-path=SCRIPTDIR
. "$(dirname "$0")/lib.sh"
. "$(dirname "$0")/_sp.sh"

P25=$(le16 2500)$(le16 2500)$(le16 2500)$(le16 2500)
senders() { # FL FR RL RR
    bg_start f1 cangen vcan0 -g 20 -I 181 -L 8 -D "$(le32 "$1")$(le32 "$2")"
    bg_start r1 cangen vcan0 -g 20 -I 281 -L 8 -D "$(le32 "$3")$(le32 "$4")"
    bg_start p1 cangen vcan0 -g 20 -I 381 -L 8 -D "$P25"
}
senders_stop() { for s in f1 r1 p1; do bg_stop "$s"; done; }
senders 1600000 1601000 1590000 1589000

sp_config daemon.toml vcan0 1
sp_start_daemon daemon daemon.toml
pid=$(bg_pid daemon)
sp_start_log log log
csv=$(sp_csv log)
FL=$(sp_col "$csv" s_fl_mm) FLAGS=$(sp_col "$csv" flags)
# last_row_is FL_MM STATE: the newest flushed row has that front-left length
# and is fresh (STATE=fresh) or stale (STATE=stale).
last_row_is() {
    tail -n 1 "$csv" | awk -F, -v c="$FL" -v g="$FLAGS" -v v="$1" -v s="$2" '
        { d = $c - v; st = ($g ~ /STALE/) ? "stale" : "fresh"; exit !(d < 1e-6 && d > -1e-6 && st == s) }'
}
wait_for 10 "fresh rows with the first lengths" last_row_is 1600 fresh

t=$(now_s)
assert_ok ip link set dev vcan0 down
senders_stop
wait_for 10 "a warning from shieldposed about the link" grep -q 'frame source failed.*down' daemon.err
log "shieldposed warned $(awk -v a="$t" -v b="$(now_s)" 'BEGIN { printf "%.2f", b - a }') s after down: $(tr -d '\033' <daemon.err | sed 's/\[[0-9;]*m//g' | grep 'frame source failed' | head -n 1 | sed 's/^.*WARN *//')"
wait_for 10 "STALE rows while vcan0 is down" last_row_is 1600 stale
log "rows STALE $(awk -v a="$t" -v b="$(now_s)" 'BEGIN { printf "%.2f", b - a }') s after down (stale_ms 500 + 1 s log flush)"
# Stay down a little longer than the reopen back-off (0.5 s, doubling):
# the daemon must ride out several failed or empty reopen attempts.
lasted() { awk -v a="$t" -v b="$(now_s)" -v d="$1" 'BEGIN { exit !(b - a >= d) }'; }
wait_for 10 "the outage to last 3 s" lasted 3
reopens=$(grep -c 'frame source failed' daemon.err)
log "$reopens 'frame source failed' warnings during the 3 s outage (the reopen succeeds on a down link, the first read fails with ENETDOWN; no back-off growth)"

t=$(now_s)
assert_ok ip link set dev vcan0 up
senders 1700000 1701000 1690000 1689000
wait_for 15 "fresh rows with the new lengths after up" last_row_is 1700 fresh
log "fresh attitudes with the new lengths $(awk -v a="$t" -v b="$(now_s)" 'BEGIN { printf "%.2f", b - a }') s after up"
bg_alive daemon || fail "shieldposed exited"
assert_eq "$pid" "$(bg_pid daemon)" "shieldposed pid"

bg_stop log
bg_stop daemon
tr -d '\033' <daemon.err | sed 's/\[[0-9;]*m//g' | grep -E 'frame source|WARN' | sed 's/^[^ ]* */# daemon: /' | head -n 12
tr -d '\033' <log.err | sed 's/\[[0-9;]*m//g' | grep -q 'logger stopped.*gaps=0' || { cat log.err; fail "the logger saw cycle gaps"; }
# The new attitude equals solve.
sp_select "$csv" s_front_mm s_rear_mm height_mm pitch_deg | tail -n 1 >last.csv
{ echo front_mm,rear_mm; cut -d, -f1,2 last.csv; } >batch-in.csv
assert_ok shieldpose solve --batch batch-in.csv >batch-out.csv
tail -n 1 batch-out.csv >b.csv
paste -d, last.csv b.csv | awk -F, '
    function abs(x) { return x < 0 ? -x : x }
    { if (abs($3 - $8) > 1e-6 || abs($4 - $9) > 1e-6) { print "daemon", $3, $4, "solve", $8, $9; exit 1 } }' ||
    fail "attitude after recovery differs from solve"
log "same PID $pid throughout, no cycle gap, recovered attitude equals solve"
