# Helpers for vcan scenarios. Source it first thing:
#     . "$(dirname "$0")/lib.sh"
# Runs under busybox ash inside the test VM; POSIX sh only.
#
# A scenario passes when it exits 0. Anything it prints (stdout and stderr)
# is shown by run.sh when it fails, so say what was expected and what was seen.
# Every wait here is bounded; nothing sleeps for a fixed time to "let things
# settle". Background processes started with bg_start are stopped on exit,
# also when the harness's time limit sends TERM.

VCAN_WORK=${VCAN_WORK:-$(pwd)}
VCAN_DATA=${VCAN_DATA:-/scenarios/data}
# Default bound of a single wait, in seconds (fractions allowed).
WAIT_S=${WAIT_S:-10}
# Poll period of wait_for, in seconds.
POLL_S=${POLL_S:-0.02}

_bg_names=""

# now_s: seconds since boot with centisecond resolution (from /proc/uptime).
now_s() { read -r _now _ </proc/uptime; echo "$_now"; }

log() { echo "# $*"; }

# fail MESSAGE...: report and end the scenario as failed.
fail() {
    echo "FAIL: $*" >&2
    exit 1
}

# run CMD...: echo the command, then run it; its status is returned.
run() {
    echo "+ $*"
    "$@"
}

# assert_eq EXPECTED ACTUAL [WHAT]
assert_eq() {
    [ "$1" = "$2" ] || fail "${3:-value}: expected '$1', got '$2'"
}

# assert_ne UNEXPECTED ACTUAL [WHAT]
assert_ne() {
    [ "$1" != "$2" ] || fail "${3:-value}: expected anything but '$1'"
}

# assert_ok CMD...: CMD must exit 0; its output is shown.
assert_ok() {
    echo "+ $*"
    "$@" || fail "command failed (exit $?): $*"
}

# assert_fails CMD...: CMD must exit non-zero; its output is shown.
assert_fails() {
    echo "+ ! $*"
    if "$@"; then fail "command succeeded but should have failed: $*"; fi
}

# assert_files_eq EXPECTED_FILE ACTUAL_FILE [WHAT]: byte-exact comparison.
assert_files_eq() {
    if ! cmp -s "$1" "$2"; then
        echo "--- expected ($1) vs actual ($2):"
        diff -u "$1" "$2"
        fail "${3:-files} differ"
    fi
}

# assert_contains FILE STRING [WHAT]: FILE has a line containing STRING.
assert_contains() {
    grep -qF -- "$2" "$1" || { echo "--- $1:"; cat "$1"; fail "${3:-$1} lacks '$2'"; }
}

# wait_for TIMEOUT_S DESCRIPTION CMD...: poll CMD until it succeeds; fail
# with DESCRIPTION once TIMEOUT_S seconds have passed.
wait_for() {
    _wf_limit=$1 _wf_what=$2
    shift 2
    _wf_end=$(awk -v n="$(now_s)" -v l="$_wf_limit" 'BEGIN { print n + l }')
    while ! "$@"; do
        if awk -v n="$(now_s)" -v e="$_wf_end" 'BEGIN { exit !(n >= e) }'; then
            "$@" && return 0
            fail "timed out after ${_wf_limit}s waiting for: $_wf_what"
        fi
        sleep "$POLL_S"
    done
}

# line_count FILE: number of lines in FILE (0 if it does not exist).
line_count() {
    if [ -f "$1" ]; then wc -l <"$1" | tr -d ' '; else echo 0; fi
}

# has_lines FILE N: FILE has at least N lines.
has_lines() { [ "$(line_count "$1")" -ge "$2" ]; }

# wait_lines FILE N [TIMEOUT_S]
wait_lines() {
    wait_for "${3:-$WAIT_S}" "$2 lines in $1" has_lines "$1" "$2"
}

# can_receivers IFACE: number of receive filters registered on IFACE by
# CAN sockets bound to it or to "any", from /proc/net/can/rcvlist_* (a
# socket with the default filter registers one; one per filter otherwise).
can_receivers() {
    cat /proc/net/can/rcvlist_* 2>/dev/null |
        awk -v d="$1" '$1 == d || $1 == "any" { n++ } END { print n + 0 }'
}

_has_receivers() { [ "$(can_receivers "$1")" -ge "$2" ]; }

# wait_receivers IFACE N [TIMEOUT_S]: wait until N receivers are bound to
# IFACE, e.g. after starting candump in the background, so that frames sent
# next cannot be missed (the kernel queues them from bind on).
wait_receivers() {
    wait_for "${3:-$WAIT_S}" "$2 CAN receiver(s) on $1" _has_receivers "$1" "$2"
}

# link_is_up IFACE: IFF_UP is set.
link_is_up() {
    _flags=$(cat "/sys/class/net/$1/flags") || return 1
    [ $(( _flags & 1 )) -eq 1 ]
}

# link_is_down IFACE: IFF_UP is clear.
link_is_down() { ! link_is_up "$1"; }

# iface_stat IFACE NAME: a counter from /sys/class/net/IFACE/statistics.
iface_stat() { cat "/sys/class/net/$1/statistics/$2"; }

# bg_start NAME CMD...: start CMD in the background; stdout goes to
# $VCAN_WORK/NAME.out, stderr to $VCAN_WORK/NAME.err.
bg_start() {
    _name=$1
    shift
    echo "+ $* &  [$_name]"
    "$@" >"$VCAN_WORK/$_name.out" 2>"$VCAN_WORK/$_name.err" &
    eval "_bg_pid_$_name=$!"
    _bg_names="$_bg_names $_name"
}

# bg_pid NAME
bg_pid() { eval "echo \"\${_bg_pid_$1:-}\""; }

# bg_alive NAME: the process is still running (zombies count as gone).
bg_alive() {
    _p=$(bg_pid "$1")
    [ -n "$_p" ] && [ -e "/proc/$_p" ] || return 1
    ! grep -q '^State:.*Z' "/proc/$_p/status" 2>/dev/null
}

_bg_gone() { ! bg_alive "$1"; }

# bg_wait NAME [TIMEOUT_S]: wait for NAME to exit by itself; fail if it does
# not within the bound, or if it exits non-zero. Returns its status.
bg_wait() {
    _p=$(bg_pid "$1")
    [ -n "$_p" ] || fail "bg_wait: no background process named $1"
    wait_for "${2:-$WAIT_S}" "$1 (pid $_p) to exit" _bg_gone "$1"
    wait "$_p"
    _rc=$?
    eval "_bg_pid_$1="
    [ "$_rc" -eq 0 ] || { bg_show "$1"; fail "$1 exited with status $_rc"; }
}

# bg_stop NAME [TIMEOUT_S]: TERM, then KILL if still there after the bound.
bg_stop() {
    _p=$(bg_pid "$1")
    [ -n "$_p" ] || return 0
    kill -TERM "$_p" 2>/dev/null
    _end=$(awk -v n="$(now_s)" -v l="${2:-5}" 'BEGIN { print n + l }')
    while bg_alive "$1"; do
        if awk -v n="$(now_s)" -v e="$_end" 'BEGIN { exit !(n >= e) }'; then
            echo "# $1 (pid $_p) ignored TERM; killing it"
            kill -KILL "$_p" 2>/dev/null
            break
        fi
        sleep "$POLL_S"
    done
    wait "$_p" 2>/dev/null
    eval "_bg_pid_$1="
}

# bg_show NAME: print the process's captured output (for diagnostics).
bg_show() {
    for _f in "$VCAN_WORK/$1.out" "$VCAN_WORK/$1.err"; do
        [ -s "$_f" ] || continue
        echo "--- $_f:"
        tail -n 50 "$_f"
    done
}

_lib_cleanup() {
    _rc=$?
    trap - EXIT
    for _n in $_bg_names; do
        [ -n "$(bg_pid "$_n")" ] || continue
        [ "$_rc" -eq 0 ] || bg_show "$_n"
        bg_stop "$_n" 2
    done
    exit "$_rc"
}

trap _lib_cleanup EXIT
trap 'echo "FAIL: terminated (time limit of ${VCAN_TIMEOUT:-?}s reached?)" >&2; exit 143' TERM
trap 'exit 130' INT
