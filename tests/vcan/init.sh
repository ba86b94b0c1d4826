#!/bin/sh
# /init of the vcan test VM (PID 1, busybox ash). Built into the initramfs by
# tests/vcan/run.sh; not meant to run on the host.
#
# Protocol on the serial console (one line each, parsed by run.sh):
#   VCAN-INIT <uptime>                      init started
#   VCAN-FATAL <message>                    setup failed; no scenario ran
#   VCAN-READY <uptime>                     modules loaded, vcan0/vcan1 exist
#   VCAN-START <name> <timeout_s>           a scenario begins
#   VCAN-OUT <name> | <line>                the scenario's stdout+stderr
#   VCAN-RESULT <name> PASS|FAIL <seconds> rc=<exit code>[ timeout]
#   VCAN-DONE <uptime>                      all scenarios ran; powering off
# Everything else on the console (kernel messages) is ignored by the parser.

export PATH=/usr/local/bin:/usr/bin:/bin:/usr/sbin:/sbin
export HOME=/root
umask 022

mount -t proc proc /proc
mount -t sysfs sysfs /sys
mount -t devtmpfs devtmpfs /dev
# devtmpfs provides /dev/console; reattach in case the initramfs lacked it.
exec </dev/console >/dev/console 2>&1
mkdir -p /dev/shm /dev/pts /tmp /run
# iceoryx2 keeps its shared memory in /dev/shm and its root path under /tmp.
mount -t tmpfs -o mode=1777 tmpfs /dev/shm
mount -t tmpfs -o mode=1777 tmpfs /tmp
mount -t devpts devpts /dev/pts 2>/dev/null

uptime_s() { read -r up _ </proc/uptime; echo "$up"; }

# exited PID: the child has ended (gone, or a zombie waiting to be reaped).
exited() {
    [ -r "/proc/$1/stat" ] || return 0
    read -r _ _ state _ <"/proc/$1/stat" || return 0
    [ "$state" = Z ]
}

fatal() {
    echo "VCAN-FATAL $*"
    poweroff -f
    exit 1
}

echo "VCAN-INIT $(uptime_s)"

. /etc/vcan/config || fatal "no /etc/vcan/config"

for m in $VCAN_MODULES; do
    insmod "/lib/modules/vcan/$m.ko" || fatal "insmod $m failed"
done
ip link set lo up

# Fresh links for every scenario: a scenario may leave a link down or change
# its MTU, and the next one must not inherit that.
setup_links() {
    ip link del dev vcan0 2>/dev/null
    ip link del dev vcan1 2>/dev/null
    # A new vcan device starts with the CAN FD MTU (72, sizeof(struct
    # canfd_frame)); MTU 16 (struct can_frame) makes vcan0 classic-only. The
    # MTU can only change while the link is down.
    ip link add dev vcan0 type vcan || return 1
    ip link set dev vcan0 mtu 16 || return 1
    ip link set dev vcan0 up || return 1
    ip link add dev vcan1 type vcan || return 1
    ip link set dev vcan1 mtu 72 || return 1
    ip link set dev vcan1 up || return 1
}
setup_links || fatal "cannot create vcan0/vcan1"

echo "VCAN-READY $(uptime_s)"

# /etc/vcan/scenarios: one "<name> <timeout_s>" per line, in run order.
while read -r name limit; do
    [ -n "$name" ] || continue
    echo "VCAN-START $name $limit"
    # Isolation: no state survives from the previous scenario.
    rm -rf /tmp/* /dev/shm/* 2>/dev/null
    mkdir -p "/tmp/work"
    setup_links || echo "VCAN-OUT $name | init: link setup failed"
    t0=$(uptime_s)
    # The scenario leads its own process group (setsid does not fork here:
    # a background child of this shell is no group leader). At the limit
    # the watchdog sends TERM to the whole group, so a foreground command
    # such as sleep dies too and lib.sh's TERM trap gets to run and report;
    # KILL follows 3 s later. (busybox timeout would signal the shell alone,
    # which defers its trap until the foreground command ends.)
    rm -f /run/vcan-timeout /run/vcan-out
    # Output streams to the console as it comes (a crash still shows what
    # led to it), each line prefixed so the host can tell it apart.
    mkfifo /run/vcan-out
    sed "s/^/VCAN-OUT $name | /" </run/vcan-out &
    prefixer=$!
    VCAN_SCENARIO=$name VCAN_TIMEOUT=$limit \
        setsid sh -c 'cd /tmp/work && exec sh "/scenarios/$1.sh"' sh "$name" \
        >/run/vcan-out 2>&1 </dev/null &
    pid=$!
    (
        sleep "$limit"
        echo "$limit" >/run/vcan-timeout
        kill -TERM -"$pid" 2>/dev/null
        sleep 3
        kill -KILL -"$pid" 2>/dev/null
    ) </dev/null >/dev/null 2>&1 &
    watchdog=$!
    wait "$pid"
    rc=$?
    t1=$(uptime_s)
    kill "$watchdog" 2>/dev/null
    # Background processes the scenario left behind hold the pipe open: end
    # its process group, give the prefixer a bounded moment to drain, then
    # end every other process (PID 1 is exempt from kill -1; kernel threads
    # ignore it).
    kill -KILL -"$pid" 2>/dev/null
    n=0
    while ! exited "$prefixer" && [ "$n" -lt 40 ]; do sleep 0.05; n=$((n + 1)); done
    kill -9 -1 2>/dev/null
    wait "$prefixer" 2>/dev/null
    secs=$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.2f", b - a }')
    note=""
    status=PASS
    [ "$rc" -eq 0 ] || status=FAIL
    # A scenario that ran out of time fails even if its TERM trap exited 0.
    if [ -e /run/vcan-timeout ]; then status=FAIL note=" timeout after ${limit}s"; fi
    echo "VCAN-RESULT $name $status $secs rc=$rc$note"
done </etc/vcan/scenarios

echo "VCAN-DONE $(uptime_s)"
poweroff -f
