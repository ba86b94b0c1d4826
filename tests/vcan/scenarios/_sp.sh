# Helpers for the scenarios that run shieldposed and its tools (sourced after
# lib.sh; POSIX sh, busybox ash). Not a scenario (the leading underscore).
#
# Conventions: the daemon runs with the default iceoryx2 service names (every
# scenario starts with a wiped /tmp and /dev/shm), logs go to ./log/, and every
# wait is bounded.

# The shared VM is emulated (TCG, no KVM): tools start in ~0.1-0.5 s there.
SP_START_S=${SP_START_S:-20}

# sp_config FILE IFACE SUPPORTS [FD] [LAYOUT] [DEADLINE_US]: a daemon config
# reading SocketCAN IFACE.
sp_config() {
    {
        echo "[face]"
        echo "supports = \"$3\""
        [ -n "${5:-}" ] && echo "layout = \"$5\""
        echo "[source]"
        echo "kind = \"socketcan\""
        echo "interface = \"$2\""
        echo "fd = ${4:-false}"
        echo "[cycle]"
        echo "period_ms = 10.0"
        echo "deadline_us = ${6:-2000.0}"
        echo "stale_ms = 500.0"
        echo "stats_interval_ms = 1000.0"
    } >"$1"
}

# sp_publishing: the daemon's attitude service answers (shieldpose status).
sp_publishing() { shieldpose status --once --timeout 1 >status.last 2>&1; }

# sp_start_daemon NAME CONFIG [ARGS...]: start shieldposed in the background
# and wait until it publishes.
sp_start_daemon() {
    _sd_name=$1 _sd_cfg=$2
    shift 2
    bg_start "$_sd_name" shieldposed --config "$_sd_cfg" --no-view "$@"
    wait_for "$SP_START_S" "shieldposed ($_sd_name) to publish" _sp_daemon_up "$_sd_name"
}
_sp_daemon_up() {
    bg_alive "$1" || { bg_show "$1"; fail "shieldposed ($1) exited during start-up"; }
    sp_publishing
}

# sp_csv DIR: the attitude CSV in DIR (the newest; not the alarm log).
sp_csv() { ls -t "$1"/attitude-2*.csv 2>/dev/null | grep -v -- '-alarms-' | head -n 1; }
# sp_alarm_csv DIR
sp_alarm_csv() { ls -t "$1"/attitude-alarms-*.csv 2>/dev/null | head -n 1; }

# sp_start_log NAME DIR: start shieldpose log into DIR and wait for its first
# flushed row.
sp_start_log() {
    mkdir -p "$2"
    bg_start "$1" shieldpose log --out "$2"
    wait_for "$SP_START_S" "shieldpose log ($1) to write its first row" _sp_log_rows "$1" "$2"
}
_sp_log_rows() {
    bg_alive "$1" || { bg_show "$1"; fail "shieldpose log ($1) exited"; }
    _f=$(sp_csv "$2")
    [ -n "$_f" ] && has_lines "$_f" 2
}

# sp_col FILE NAME: 1-based index of column NAME in the CSV header of FILE.
sp_col() {
    head -n 1 "$1" | tr ',' '\n' | awk -v n="$2" '$0 == n { print NR; f = 1; exit } END { if (!f) exit 1 }' ||
        fail "no column $2 in $1"
}

# sp_select FILE COLUMN...: print the named columns of every data row
# (comma-separated), from every file given with -f before the names.
# Usage: sp_select CSV support cycle s_front_mm ...
sp_select() {
    _f=$1
    shift
    _idx=""
    for _c in "$@"; do _idx="$_idx $(sp_col "$_f" "$_c")"; done
    awk -F, -v idx="$_idx" 'BEGIN { n = split(idx, c, " ") }
        NR > 1 { s = $(c[1]); for (i = 2; i <= n; i++) s = s "," $(c[i]); print s }' "$_f"
}

# le32 N: the 8 hex digits of N as u32 little-endian.
le32() { awk -v v="$1" 'BEGIN { for (i = 0; i < 4; i++) { printf "%02X", v % 256; v = int(v / 256) } }'; }
# le16 N
le16() { awk -v v="$1" 'BEGIN { for (i = 0; i < 2; i++) { printf "%02X", v % 256; v = int(v / 256) } }'; }

# sp_stats_line: the newest "daemon ..." line of shieldpose status (the
# DaemonStats summary). `status --once` prints as soon as an attitude sample
# arrives, before any statistics sample (they come once a second and the
# viewer gets no history of them), so it never shows that line: run the live
# view for 2.5 s instead and keep its last daemon line (also in status.last).
sp_stats_line() {
    wait_for 15 "a status view with daemon statistics" _sp_has_stats
    cat status.last
}
_sp_has_stats() {
    timeout 3 shieldpose status --refresh-ms 250 >status.live 2>&1
    tr -d '\033' <status.live | sed 's/\[[0-9;]*[A-Za-z]//g' | grep '^daemon ' | tail -n 1 >status.last
    [ -s status.last ]
}

# sp_stat NAME: a number after "NAME " in the daemon line (e.g. "deadline
# misses", "rejected frames").
sp_stat() {
    sp_stats_line | awk -v k="$1" '{ i = index($0, k " "); if (!i) exit 1; s = substr($0, i + length(k) + 1); split(s, w, " "); print w[1] + 0 }'
}
