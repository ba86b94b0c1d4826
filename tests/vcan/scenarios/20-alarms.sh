#!/bin/sh
# Alarms end to end: cangen sends two supports' frames periodically on vcan0
# (default face layout, 50 Hz per frame); shieldposed solves them,
# shieldpose alarm evaluates its rules and publishes raise/clear records,
# shieldpose log writes them to its alarm CSV. A pressure drop on support 1
# (all four columns 25 -> 10 MPa) raises not_set and clears when the pressure
# is back; silencing support 2's node (its three senders stopped) raises
# stale_sensor and clears when it sends again. The alarm log must hold exactly
# those four records, in that order.
#
# Debounce is shortened (raise 200 ms, clear 500 ms) to keep the test short;
# deadline_miss is switched off here (the emulated VM misses the 2 ms default
# deadline now and then, which 30-hostile-bus measures).
# vcan-timeout: 90
# shellcheck source-path=SCRIPTDIR
. "$(dirname "$0")/lib.sh"
. "$(dirname "$0")/_sp.sh"

P25=$(le16 2500)$(le16 2500)$(le16 2500)$(le16 2500)
P10=$(le16 1000)$(le16 1000)$(le16 1000)$(le16 1000)
# sender NAME ID DATA: one frame every 20 ms.
sender() { bg_start "$1" cangen vcan0 -g 20 -I "$2" -L 8 -D "$3"; }
node_start() { # NODE FL FR RL RR (um)
    sender "f$1" "$(printf %X $((0x180 + $1)))" "$(le32 "$2")$(le32 "$3")"
    sender "r$1" "$(printf %X $((0x280 + $1)))" "$(le32 "$4")$(le32 "$5")"
    sender "p$1" "$(printf %X $((0x380 + $1)))" "$P25"
}
node_start 1 1600000 1601000 1590000 1589000
node_start 2 1650000 1651500 1620000 1619000

cat >alarm.toml <<'EOF'
[debounce]
raise_after_ms = 200.0
clear_after_ms = 500.0
[rules.stale_sensor]
raise_after_ms = 200.0
clear_after_ms = 500.0
[rules.solver_failure]
raise_after_ms = 200.0
clear_after_ms = 500.0
[rules.deadline_miss]
enabled = false
EOF

sp_config daemon.toml vcan0 1-2 false "" 8000.0
sp_start_daemon daemon daemon.toml
bg_start alarm shieldpose alarm --config alarm.toml
wait_for "$SP_START_S" "shieldpose alarm to run" grep -q 'alarm rules running' alarm.err
sp_start_log log log
# The alarm CSV is created with the first record.
alarms=log/attitude-alarms-\*.csv

# alarm_seen RULE SUPPORT TRANSITION: the alarm log has that record.
alarm_seen() {
    alarms=$(sp_alarm_csv log)
    [ -n "$alarms" ] || return 1
    awk -F, -v r="$1" -v s="$2" -v t="$3" '$4 == r && $5 == s && $6 == t { f = 1 } END { exit !f }' "$alarms"
}
# await RULE SUPPORT TRANSITION SINCE: wait (bounded) and print the delay.
await() {
    wait_for 15 "$1 $3 for support $2 in $alarms" alarm_seen "$1" "$2" "$3"
    log "$1 support $2: $3 record in the alarm log $(awk -v a="$4" -v b="$(now_s)" 'BEGIN { printf "%.2f", b - a }') s after the change (debounce + 1 s log flush)"
}

# Baseline: both supports fresh for a while, no alarm raised.
fresh_rows() {
    f=$(sp_csv log)
    [ -n "$f" ] && [ "$(sp_select "$f" cycle support flags | tail -n 100 |
        awk -F, '$3 !~ /STALE|MISSING/ { n[$2]++ } END { print (n[1] > 20 && n[2] > 20) }')" = 1 ]
}
wait_for 15 "fresh rows of supports 1 and 2 in the log" fresh_rows
[ -z "$(sp_alarm_csv log)" ] || { cat "$(sp_alarm_csv log)"; fail "alarms raised before any fault"; }

# 1. Pressure drop on support 1, then recovery.
bg_stop p1
t=$(now_s)
sender p1low 381 "$P10"
await not_set 1 raise "$t"
bg_stop p1low
t=$(now_s)
sender p1 381 "$P25"
await not_set 1 clear "$t"

# 2. Support 2's node falls silent, then sends again.
bg_stop f2
bg_stop r2
bg_stop p2
t=$(now_s)
await stale_sensor 2 raise "$t"
t=$(now_s)
node_start 2 1650000 1651500 1620000 1619000
await stale_sensor 2 clear "$t"

bg_stop log
bg_stop alarm
grep -q 'logger stopped' log.err || { bg_show log; fail "the logger did not stop cleanly"; }
echo "--- alarm log ($alarms):"
cat "$alarms"
awk -F, 'NR > 1 { print $4, $5, $6 }' "$alarms" >got
printf 'not_set 1 raise\nnot_set 1 clear\nstale_sensor 2 raise\nstale_sensor 2 clear\n' >expected
assert_files_eq expected got "alarm records (rule support transition)"
# The alarm tool itself reported the same on stderr (tracing; colours stripped).
tr -d '\033' <alarm.err | sed 's/\[[0-9;]*m//g' >alarm.txt
[ "$(grep -c 'ALARM raised' alarm.txt)" -eq 2 ] && [ "$(grep -c 'alarm cleared' alarm.txt)" -eq 2 ] ||
    { cat alarm.txt; fail "shieldpose alarm's own log does not show 2 raises and 2 clears"; }
log "pressure drop and silent node each raised their alarm once and cleared it once"
