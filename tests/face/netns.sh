#!/usr/bin/env bash
# Face test topology in network namespaces: two support PCs and the surface PC on one host.
#
#   pc1 [sp-surf 10.77.1.2/24] <--veth--> [sp-pc1 10.77.1.1/24] surface
#   pc2 [sp-surf 10.77.2.2/24] <--veth--> [sp-pc2 10.77.2.1/24] surface
#
# Each namespace also has its own /dev/shm and /tmp (tmpfs), shared by every process started in
# it with `exec` and by nobody else, so iceoryx2 (shared memory under /dev/shm, node and service
# files under /tmp/iceoryx2) cannot shortcut the network between the namespaces. The namespaces
# share the host's clock. No address is routed outside the three namespaces.
#
# Usage (as root; from anywhere):
#   tests/face/netns.sh up                 create the three namespaces (after a `down`, so it is
#                                          re-runnable); on any failure it removes what it made
#   tests/face/netns.sh down               kill every process left in them and remove them and
#                                          their tmpfs; idempotent, never fails
#   tests/face/netns.sh exec NS CMD [ARG..]  run CMD in namespace NS (pc1, pc2, surface) with that
#                                          namespace's private /dev/shm and /tmp; every step
#                                          exec's the next, so `netns.sh exec NS CMD &` gives
#                                          $! = CMD's pid (kill it, read /proc/$!/stat) and
#                                          the exit code is CMD's (125: the mounts failed)
#   tests/face/netns.sh root NS            print the host directory that holds NS's tmpfs:
#                                          <root>/tmp is NS's /tmp, <root>/shm its /dev/shm
#                                          (read a namespace's files from the host there)
#   tests/face/netns.sh status             list the namespaces, their addresses and processes
#
# Or source it (`. tests/face/netns.sh`) and call netns_up, netns_down, netns_exec NS CMD..,
# netns_root NS (netns_exec runs CMD as a child; use the script form for CMD's own pid).
# Typical test:
#   tests/face/netns.sh up; trap 'tests/face/netns.sh down' EXIT
#   tests/face/netns.sh exec pc1 target/release/shieldposed --config pc1.toml & ...
#
# Paths: CMD and its files must live outside /tmp and /dev/shm (those are the private tmpfs in
# the namespace), e.g. under the repository or an out/ directory.
#
# Environment: NETNS_PREFIX (default empty) is put before the three names and the tmpfs
# directory, for two topologies side by side (e.g. NETNS_PREFIX=bench-: bench-pc1, ...). The
# interfaces and addresses inside the namespaces stay the same.

NETNS_PREFIX=${NETNS_PREFIX:-}
NETNS_RUN_DIR=${NETNS_RUN_DIR:-/run/shieldpose-netns}
NETNS_NAMES="pc1 pc2 surface"

_netns_name() { echo "${NETNS_PREFIX}$1"; }
netns_root() { echo "$NETNS_RUN_DIR/${NETNS_PREFIX}$1"; }
_netns_exists() { ip netns list 2>/dev/null | grep -q "^$1\( \|$\)"; }

_netns_check() {
    case " $NETNS_NAMES " in
    *" $1 "*) ;;
    *) echo "netns.sh: unknown namespace '$1' (one of: $NETNS_NAMES)" >&2; return 2 ;;
    esac
}

netns_down() {
    local n ns root pids
    for n in $NETNS_NAMES; do
        ns=$(_netns_name "$n")
        if _netns_exists "$ns"; then
            pids=$(ip netns pids "$ns" 2>/dev/null)
            if [ -n "$pids" ]; then
                # shellcheck disable=SC2086
                kill -TERM $pids 2>/dev/null
                for _ in 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15; do
                    [ -z "$(ip netns pids "$ns" 2>/dev/null)" ] && break
                    sleep 0.2
                done
                pids=$(ip netns pids "$ns" 2>/dev/null)
                # shellcheck disable=SC2086
                [ -n "$pids" ] && kill -KILL $pids 2>/dev/null
            fi
            ip netns del "$ns" 2>/dev/null
        fi
        root=$(netns_root "$n")
        if [ -d "$root" ]; then
            mountpoint -q "$root" && umount -l "$root" 2>/dev/null
            rm -rf "$root" 2>/dev/null
        fi
    done
    return 0
}

_netns_up() {
    local n ns root s i
    for n in $NETNS_NAMES; do
        ns=$(_netns_name "$n")
        ip netns add "$ns" || return 1
        ip -n "$ns" link set lo up || return 1
        root=$(netns_root "$n")
        mkdir -p "$root" || return 1
        mount -t tmpfs -o size=512m,mode=0755 "shieldpose-netns-$ns" "$root" || return 1
        mkdir -p "$root/shm" "$root/tmp" && chmod 1777 "$root/shm" "$root/tmp" || return 1
    done
    s=$(_netns_name surface)
    for i in 1 2; do
        ns=$(_netns_name "pc$i")
        ip link add name "sp-pc$i" netns "$s" type veth peer name sp-surf netns "$ns" || return 1
        ip -n "$ns" addr add "10.77.$i.2/24" dev sp-surf || return 1
        ip -n "$s" addr add "10.77.$i.1/24" dev "sp-pc$i" || return 1
        ip -n "$ns" link set sp-surf up || return 1
        ip -n "$s" link set "sp-pc$i" up || return 1
    done
    # Both ends of each veth carry (there is no ping here: wait for LOWER_UP, a few ms).
    for i in 1 2; do
        ns=$(_netns_name "pc$i")
        for _ in $(seq 50); do
            if ip -n "$ns" link show sp-surf | grep -q LOWER_UP \
                && ip -n "$s" link show "sp-pc$i" | grep -q LOWER_UP; then
                continue 2
            fi
            sleep 0.1
        done
        echo "netns.sh: link pc$i <-> surface does not come up" >&2
        return 1
    done
}

netns_up() {
    netns_down
    if ! _netns_up; then
        echo "netns.sh: up failed, removing what was made" >&2
        netns_down
        return 1
    fi
}

netns_exec() {
    [ $# -ge 2 ] || { echo "usage: netns.sh exec NS CMD [ARG..]" >&2; return 2; }
    _netns_check "$1" || return 2
    local ns root
    ns=$(_netns_name "$1"); root=$(netns_root "$1"); shift
    [ -d "$root/shm" ] || { echo "netns.sh: namespace $ns is not up" >&2; return 1; }
    # `ip netns exec` gives a mount namespace of its own (slave of the host's); unshare makes it
    # private, and the namespace's tmpfs is bound over /dev/shm and /tmp before CMD runs.
    ${_NETNS_EXEC:-} ip netns exec "$ns" unshare -m --propagation private sh -c '
        mount --bind "$0/shm" /dev/shm && mount --bind "$0/tmp" /tmp || exit 125
        exec "$@"' "$root" "$@"
}

netns_status() {
    local n ns
    for n in $NETNS_NAMES; do
        ns=$(_netns_name "$n")
        if _netns_exists "$ns"; then
            echo "== $ns (tmpfs $(netns_root "$n"))"
            ip -n "$ns" -br addr show | grep -v '^lo '
            echo "   pids: $(ip netns pids "$ns" | tr '\n' ' ')"
        else
            echo "== $ns: down"
        fi
    done
}

if [ "${BASH_SOURCE[0]}" = "$0" ]; then
    cmd=${1:-}
    [ $# -gt 0 ] && shift
    case "$cmd" in
    up) netns_up ;;
    down) netns_down ;;
    exec) _NETNS_EXEC=exec netns_exec "$@" ;;
    root) _netns_check "${1:-}" && netns_root "$1" ;;
    status) netns_status ;;
    *) sed -n '2,/^$/p' "$0" | sed 's/^# \{0,1\}//'; exit 2 ;;
    esac
fi
