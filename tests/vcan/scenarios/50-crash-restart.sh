#!/bin/sh
# vcan-timeout: 90
# Crash: kill -9 shieldposed while shieldpose log (and the frames) keep
# running, then start it again with the same config. The new instance must
# come up (nothing the dead one left in /dev/shm or /tmp/iceoryx2 blocks it),
# and the logger, never restarted, must resume logging its cycles (it notes
# the cycle number going back as a daemon restart).
# shellcheck source-path=SCRIPTDIR
. "$(dirname "$0")/lib.sh"
. "$(dirname "$0")/_sp.sh"

P25=$(le16 2500)$(le16 2500)$(le16 2500)$(le16 2500)
bg_start f1 cangen vcan0 -g 20 -I 181 -L 8 -D "$(le32 1600000)$(le32 1601000)"
bg_start r1 cangen vcan0 -g 20 -I 281 -L 8 -D "$(le32 1590000)$(le32 1589000)"
bg_start p1 cangen vcan0 -g 20 -I 381 -L 8 -D "$P25"

sp_config daemon.toml vcan0 1
sp_start_daemon daemon daemon.toml
sp_start_log log log
logpid=$(bg_pid log)
csv=$(sp_csv log)
CYC=$(sp_col "$csv" cycle)
max_cycle() { awk -F, -v c="$CYC" 'NR > 1 && $c + 0 > m { m = $c + 0 } END { print m + 0 }' "$csv"; }
logged_to() { [ "$(max_cycle)" -ge "$1" ]; }
wait_for 10 "cycle 100 logged" logged_to 100
rows_before=$(line_count "$csv")
log "first instance: pid $(bg_pid daemon), logged up to cycle $(max_cycle)"

t=$(now_s)
assert_ok kill -9 "$(bg_pid daemon)"
wait_for 5 "the daemon to die" _bg_gone daemon
wait "$(bg_pid daemon)" 2>/dev/null
log "left behind: $(ls /dev/shm | wc -l) files in /dev/shm, $(find /tmp/iceoryx2 -type f 2>/dev/null | wc -l) in /tmp/iceoryx2"

sp_start_daemon daemon2 daemon.toml
log "second instance publishing $(awk -v a="$t" -v b="$(now_s)" 'BEGIN { printf "%.2f", b - a }') s after kill -9 (pid $(bg_pid daemon2))"
# The logger's newest rows come from the new instance: cycle numbers small
# again and increasing.
restarted() {
    tail -n 1 "$csv" | awk -F, -v c="$CYC" '{ exit !($c + 0 >= 50) }' &&
        awk -F, -v c="$CYC" -v r="$rows_before" 'NR > r && $c + 0 < 20 { f = 1 } END { exit !f }' "$csv"
}
wait_for 20 "the logger to log the new instance's cycles" restarted
bg_alive log || fail "shieldpose log exited"
assert_eq "$logpid" "$(bg_pid log)" "logger pid"
log "logger (pid $logpid) resumed $(awk -v a="$t" -v b="$(now_s)" 'BEGIN { printf "%.2f", b - a }') s after kill -9; now at cycle $(tail -n 1 "$csv" | cut -d, -f"$CYC")"
tr -d '\033' <daemon2.err | sed 's/\[[0-9;]*m//g' | grep -iE 'clean|crash|dead|stale' | sed 's/^[^ ]* */# daemon2: /'
bg_stop log
bg_stop daemon2
tr -d '\033' <log.err | sed 's/\[[0-9;]*m//g' | grep -E 'restart|went back|logger stopped' | sed 's/^[^ ]* */# log: /'
tr -d '\033' <log.err | sed 's/\[[0-9;]*m//g' | grep -q 'logger stopped.*restarts=1' || fail "the logger did not count exactly one daemon restart"
