#!/usr/bin/env bash
# End-to-end tests on a virtual CAN bus: boots Debian's CAN-capable kernel in
# qemu (TCG) with a busybox initramfs, creates vcan0 (classic) and vcan1
# (CAN FD, MTU 72) inside, and runs tests/vcan/scenarios/*.sh there, each
# under its own time limit. The host kernel has no CAN support, hence the VM.
#
# Usage: bash tests/vcan/run.sh [--only NAME]... [--timeout SECS] [--keep]
#                               [--bin PATH]... [--no-build]
# See tests/vcan/README.md. Exit status: 0 all scenarios passed, 1 a
# scenario failed or never reported, 2 usage or setup error (the closing
# line then counts every selected scenario as failed).
set -euo pipefail

HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
REPO=$(cd "$HERE/../.." && pwd)
CACHE=$HERE/cache
OUT=$HERE/out
SCENARIOS_DIR=$HERE/scenarios

# Project binaries packed by default, when built (target/release/NAME).
DEFAULT_BINS=(shieldposed shieldpose)
# can-utils programs packed into the VM.
CAN_UTILS=(candump cansend canplayer cangen cansequence)
# Kernel modules to load; their dependencies are resolved from the modules'
# own modinfo and loaded first.
KMODS=(can can-raw can-dev vcan)
# Debian packages the harness needs on the host.
PACKAGES=(qemu-system-x86 busybox-static cpio can-utils)
# Default time limit of one scenario, in seconds (a scenario may declare its
# own with a "# vcan-timeout: SECS" line; --timeout overrides both).
DEFAULT_TIMEOUT=60
# Bound on everything in the VM that is not a scenario (firmware, kernel
# boot, module loading, poweroff).
BOOT_BUDGET=120
QEMU_APPEND="console=ttyS0 quiet panic=-1"

ONLY=()
BINS=()
TIMEOUT=""
KEEP=0
NO_BUILD=0
SELECTED=()
APT_UPDATED=0
WORK=""
QEMU_PID=""
FOLLOW_PID=""
SUMMARY_PRINTED=0

say() { printf 'vcan: %s\n' "$*"; }
warn() { printf 'vcan: warning: %s\n' "$*" >&2; }

# die MESSAGE: setup failed (cleanup prints the closing line).
die() {
    printf 'vcan: error: %s\n' "$*" >&2
    exit 2
}

usage() {
    cat <<'EOF'
Usage: bash tests/vcan/run.sh [--only NAME]... [--timeout SECS] [--keep]
                              [--bin PATH]... [--no-build]
Runs tests/vcan/scenarios/*.sh in a qemu VM with vcan0 and vcan1 (CAN FD).

  --only NAME    run only scenario NAME (file name without .sh; the numeric
                 prefix may be left out); repeatable
  --timeout SECS time limit of each scenario (default: the scenario's
                 "# vcan-timeout:" line, else 60)
  --keep         keep the built initramfs in tests/vcan/out/
  --bin PATH     pack this host binary (and its shared libraries); repeatable;
                 replaces the default project binaries and skips cargo build
  --no-build     do not run cargo build; pack what target/release/ has

Exit status: 0 all passed; 1 a scenario failed or never reported; 2 usage
or setup error. See tests/vcan/README.md.
EOF
}

now() { printf '%s' "$EPOCHREALTIME"; }
# since T0 [T1]: seconds between two now() stamps, one decimal.
since() { awk -v a="$1" -v b="${2:-$EPOCHREALTIME}" 'BEGIN { printf "%.1f", b - a }'; }

cleanup() {
    local rc=$?
    # A run that stopped before its results counts every selected scenario
    # as failed, so the closing line never hides that nothing ran.
    if ((rc != 0 && !SUMMARY_PRINTED && ${#SELECTED[@]})); then
        printf 'vcan: stopped before any scenario ran (exit %d)\n' "$rc" >&2
        printf '%d passed, %d failed\n' 0 "${#SELECTED[@]}"
    fi
    if [[ -n $QEMU_PID ]] && kill -0 "$QEMU_PID" 2>/dev/null; then
        kill -TERM "$QEMU_PID" 2>/dev/null || true
        wait "$QEMU_PID" 2>/dev/null || true
    fi
    if [[ -n $FOLLOW_PID ]] && kill -0 "$FOLLOW_PID" 2>/dev/null; then
        kill -TERM "$FOLLOW_PID" 2>/dev/null || true
    fi
    if [[ -n $WORK && -d $WORK ]]; then rm -rf "$WORK"; fi
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

while (($#)); do
    case $1 in
        --only) [[ $# -ge 2 ]] || { usage >&2; exit 2; }; ONLY+=("${2%.sh}"); shift 2 ;;
        --timeout)
            [[ $# -ge 2 && $2 =~ ^[1-9][0-9]*$ ]] || { echo "--timeout needs a positive number of seconds" >&2; exit 2; }
            TIMEOUT=$2; shift 2 ;;
        --keep) KEEP=1; shift ;;
        --bin)
            [[ $# -ge 2 ]] || { usage >&2; exit 2; }
            [[ -f $2 && -x $2 ]] || { echo "--bin $2: not an executable file" >&2; exit 2; }
            BINS+=("$(realpath "$2")"); shift 2 ;;
        --no-build) NO_BUILD=1; shift ;;
        -h|--help) usage; exit 0 ;;
        *) echo "unknown option: $1" >&2; usage >&2; exit 2 ;;
    esac
done

T_START=$(now)

# ---- scenarios -------------------------------------------------------------
# Every scenarios/*.sh except lib.sh and helpers named _*.sh, in C-locale
# order.
ALL=()
while IFS= read -r f; do
    n=$(basename "$f" .sh)
    [[ $n == lib || $n == _* ]] && continue
    # The name travels through the guest's sed and the result lines.
    [[ $n =~ ^[A-Za-z0-9][A-Za-z0-9._-]*$ ]] || { echo "vcan: error: scenario file name '$n.sh' has characters other than A-Z a-z 0-9 . _ -" >&2; exit 2; }
    ALL+=("$n")
done < <(find "$SCENARIOS_DIR" -maxdepth 1 -name '*.sh' -type f | LC_ALL=C sort)
((${#ALL[@]})) || { echo "vcan: error: no scenarios in $SCENARIOS_DIR" >&2; exit 2; }

if ((${#ONLY[@]})); then
    picked=()
    for want in "${ONLY[@]}"; do
        hit=""
        for n in "${ALL[@]}"; do
            if [[ $n == "$want" || ${n#[0-9][0-9]-} == "$want" ]]; then hit=$n; break; fi
        done
        [[ -n $hit ]] || { echo "vcan: error: no scenario named '$want' (have: ${ALL[*]})" >&2; exit 2; }
        [[ " ${picked[*]} " == *" $hit "* ]] || picked+=("$hit")
    done
    # Keep the directory order whatever order --only came in.
    mapfile -t SELECTED < <(printf '%s\n' "${picked[@]}" | LC_ALL=C sort)
else
    SELECTED=("${ALL[@]}")
fi

# scenario_timeout NAME
scenario_timeout() {
    local declared
    if [[ -n $TIMEOUT ]]; then echo "$TIMEOUT"; return; fi
    declared=$(awk 'NR > 20 { exit } /^# vcan-timeout: *[0-9]+/ { sub(/^# vcan-timeout: */, ""); print $1 + 0; exit }' "$SCENARIOS_DIR/$1.sh")
    echo "${declared:-$DEFAULT_TIMEOUT}"
}

mkdir -p "$CACHE" "$OUT"
# One run at a time per checkout: runs share cache/ and out/.
exec 9>"$CACHE/.lock"
flock -w 900 9 || die "another run.sh holds $CACHE/.lock"

# ---- host packages ---------------------------------------------------------
as_root() {
    if ((EUID == 0)); then "$@"
    elif command -v sudo >/dev/null; then sudo "$@"
    else die "need root (or sudo) to run: $*"
    fi
}

apt_update_once() {
    ((APT_UPDATED)) && return 0
    say "apt-get update"
    as_root apt-get update -qq >"$OUT/apt.log" 2>&1 || { tail -n 20 "$OUT/apt.log" >&2; die "apt-get update failed"; }
    APT_UPDATED=1
}

missing=()
for p in "${PACKAGES[@]}"; do
    [[ $(dpkg-query -W -f='${db:Status-Status}' "$p" 2>/dev/null) == installed ]] || missing+=("$p")
done
if ((${#missing[@]})); then
    T_APT=$(now)
    apt_update_once
    say "installing ${missing[*]}"
    as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" \
        >>"$OUT/apt.log" 2>&1 || { tail -n 20 "$OUT/apt.log" >&2; die "apt-get install ${missing[*]} failed"; }
    say "packages ready after $(since "$T_APT") s"
fi
command -v qemu-system-x86_64 >/dev/null || die "qemu-system-x86_64 not found after installing qemu-system-x86"
if [[ ! -x /bin/busybox ]] || ldd /bin/busybox >/dev/null 2>&1; then
    die "/bin/busybox is missing or not static (busybox-static)"
fi

# ---- kernel ----------------------------------------------------------------
# kernel_package: "NAME VERSION" of the exact package that the candidate
# linux-image-amd64 depends on, e.g. "linux-image-6.1.0-58-amd64 6.1.194-1"
# from "Depends: linux-image-6.1.0-58-amd64 (= 6.1.194-1)"; empty if apt
# does not know it. Never a glob: that would fetch every kernel.
kernel_package() {
    apt-cache show --no-all-versions linux-image-amd64 2>/dev/null |
        awk '/^Depends: / && !p {
                 if (match($0, /linux-image-[0-9][^ ,(]*-amd64 \(= [^)]*\)/)) {
                     split(substr($0, RSTART, RLENGTH), f, /[ ()=]+/); p = f[1] " " f[2]
                 }
             }
             END { print p }' || true
}
lists_fresh() {
    # Package lists younger than a day count as current.
    [[ -n $(find /var/lib/apt/lists -maxdepth 1 -name '*_Packages*' -mmin -1440 -print -quit 2>/dev/null) ]]
}
# resolve_kernel: kernel_package, remembered in cache/kernel/resolved until
# the package lists change (apt-cache takes seconds to answer).
resolve_kernel() {
    local memo=$CACHE/kernel/resolved
    if [[ -s $memo && -z $(find /var/lib/apt/lists -maxdepth 1 -name '*_Packages*' -newer "$memo" -print -quit 2>/dev/null) ]]; then
        cat "$memo"
        return
    fi
    local r
    r=$(kernel_package)
    if [[ -n $r ]]; then mkdir -p "$CACHE/kernel"; printf '%s\n' "$r" >"$memo"; fi
    printf '%s\n' "$r"
}

# extract_vmlinux BZIMAGE OUT: the uncompressed ELF kernel inside a bzImage.
# qemu boots it directly through its PVH entry point, which saves the ~10 s
# that decompressing the kernel takes under TCG.
extract_vmlinux() {
    local img=$1 out=$2 magic tool pos
    for magic in 'xz:\xFD7zXZ\x00' 'zstd:\x28\xB5\x2F\xFD' 'gzip:\x1F\x8B\x08'; do
        tool=${magic%%:*}
        command -v "$tool" >/dev/null || continue
        while read -r pos; do
            [[ -n $pos ]] || continue
            tail -c +$((pos + 1)) "$img" | "$tool" -dc 2>/dev/null >"$out" || true
            if [[ $(head -c 4 "$out" | od -An -c | tr -d ' ') == 177ELF ]]; then return 0; fi
        done < <(LC_ALL=C grep -obUaP "${magic#*:}" "$img" | cut -d: -f1)
    done
    rm -f "$out"
    return 1
}

# modinfo_field KO FIELD: a field of a module's .modinfo section (key=value
# strings separated by NULs), without needing kmod on the host.
modinfo_field() {
    tr '\0' '\n' <"$1" | LC_ALL=C awk -v k="$2=" 'index($0, k) == 1 && !f { f = 1; v = substr($0, length(k) + 1) } END { print v }' 
}

# fetch_kernel PKG VERSION DEST: download, unpack, keep vmlinuz and the
# modules (decompressed, dependencies first) in DEST.
fetch_kernel() {
    local pkg=$1 ver=$2 dest=$3 tmp deb root vmlinuz moddir order=()
    rm -rf "$CACHE"/.fetch.* # left by an interrupted run (we hold the lock)
    tmp=$(mktemp -d "$CACHE/.fetch.XXXXXX")
    say "downloading $pkg=$ver"
    (cd "$tmp" && apt-get download -q=2 "$pkg=$ver") >"$OUT/apt-download.log" 2>&1 ||
        { tail -n 20 "$OUT/apt-download.log" >&2; rm -rf "$tmp"; die "apt-get download $pkg=$ver failed"; }
    deb=$(find "$tmp" -maxdepth 1 -name '*.deb' -print -quit)
    root=$tmp/root
    dpkg-deb -x "$deb" "$root"
    vmlinuz=$(find "$root/boot" -maxdepth 1 -name 'vmlinuz-*' -print -quit)
    [[ -n $vmlinuz ]] || die "$pkg has no /boot/vmlinuz-*"
    moddir=$(find "$root/lib/modules" -mindepth 1 -maxdepth 1 -type d -print -quit)
    [[ -n $moddir ]] || die "$pkg has no /lib/modules/<version>"
    mkdir -p "$tmp/out/modules"
    # The bzImage is what a fallback boots; vmlinux (PVH) is what boots fast.
    cp "$vmlinuz" "$tmp/out/vmlinuz"
    if grep -q '^CONFIG_PVH=y' "$root"/boot/config-* 2>/dev/null && extract_vmlinux "$vmlinuz" "$tmp/out/vmlinux"; then
        :
    else
        warn "no PVH vmlinux could be extracted from $pkg; booting the compressed kernel (slower)"
    fi

    # add_module NAME: NAME's dependencies, then NAME.
    add_module() {
        local name=$1 alt file ko dep
        [[ " ${order[*]} " == *" $name "* ]] && return 0
        alt=${name//_/-}
        file=$(find "$moddir/kernel" \( -name "$name.ko*" -o -name "$alt.ko*" -o -name "${name//-/_}.ko*" \) -print -quit)
        [[ -n $file ]] || die "module $name not found in $pkg"
        ko=$tmp/out/modules/$name.ko
        case $file in
            *.ko) cp "$file" "$ko" ;;
            *.ko.xz) xz -dc "$file" >"$ko" ;;
            *.ko.gz) gzip -dc "$file" >"$ko" ;;
            *.ko.zst)
                command -v zstd >/dev/null || { apt_update_once; as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq zstd >>"$OUT/apt.log" 2>&1; }
                zstd -q -dc "$file" >"$ko" ;;
            *) die "unknown module format: $file" ;;
        esac
        for dep in $(modinfo_field "$ko" depends | tr ',' ' '); do add_module "$dep"; done
        order+=("$name")
    }
    for m in "${KMODS[@]}"; do add_module "$m"; done
    printf '%s\n' "${order[@]}" >"$tmp/out/modules.order"
    printf '%s %s\n' "$pkg" "$ver" >"$tmp/out/package"
    rm -rf "$dest"
    mkdir -p "$(dirname "$dest")"
    mv "$tmp/out" "$dest"
    rm -rf "$tmp"
}

# kernel_cache_complete DIR: DIR holds every module of KMODS.
kernel_cache_complete() {
    local m
    for m in "${KMODS[@]}"; do
        grep -qx -- "$m" "$1/modules.order" 2>/dev/null && [[ -f $1/modules/$m.ko ]] || return 1
    done
}

T_KERNEL=$(now)
lists_fresh || apt_update_once
RESOLVED=$(resolve_kernel)
if [[ -z $RESOLVED ]] && ((!APT_UPDATED)); then apt_update_once; RESOLVED=$(resolve_kernel); fi
KDIR=""
KSTATE=cached
if [[ -n $RESOLVED ]]; then
    read -r KPKG KVER <<<"$RESOLVED"
    KDIR=$CACHE/kernel/${KPKG}_${KVER//[^A-Za-z0-9.+~-]/_}
    if [[ ! -f $KDIR/package ]] || ! kernel_cache_complete "$KDIR"; then
        fetch_kernel "$KPKG" "$KVER" "$KDIR"
        KSTATE=downloaded
        # Older kernels in the cache are of no further use.
        find "$CACHE/kernel" -mindepth 1 -maxdepth 1 -type d ! -path "$KDIR" -exec rm -rf {} +
    fi
else
    # No package lists (offline?): fall back to the newest cached kernel.
    KDIR=$(find "$CACHE/kernel" -mindepth 2 -maxdepth 2 -name package -printf '%T@ %h\n' 2>/dev/null | sort -rn | head -n 1 | cut -d' ' -f2-)
    [[ -n $KDIR ]] || die "cannot resolve linux-image-amd64's kernel package and nothing is cached"
    warn "cannot resolve linux-image-amd64; using cached $(cat "$KDIR/package")"
fi
read -r KPKG KVER <"$KDIR/package"
mapfile -t MODULE_ORDER <"$KDIR/modules.order"
KERNEL_IMAGE=$KDIR/vmlinux
[[ -f $KERNEL_IMAGE ]] || KERNEL_IMAGE=$KDIR/vmlinuz
say "kernel $KPKG $KVER ($KSTATE, $(since "$T_KERNEL") s); modules: ${MODULE_ORDER[*]}"

# ---- project binaries ------------------------------------------------------
if ((${#BINS[@]} == 0)); then
    TARGET=${CARGO_TARGET_DIR:-$REPO/target}
    if ((!NO_BUILD)); then
        if command -v cargo >/dev/null && [[ -f $REPO/Cargo.toml ]]; then
            T_BUILD=$(now)
            say "cargo build --release --workspace --bins"
            (cd "$REPO" && cargo build --release --workspace --bins) || die "cargo build failed"
            say "build took $(since "$T_BUILD") s"
        else
            warn "cargo or Cargo.toml not found; not building"
        fi
    fi
    for b in "${DEFAULT_BINS[@]}"; do
        [[ -x $TARGET/release/$b ]] && BINS+=("$TARGET/release/$b")
    done
    ((${#BINS[@]})) || warn "no project binaries (${DEFAULT_BINS[*]}) in $TARGET/release; packing can-utils only"
fi

# ---- initramfs -------------------------------------------------------------
T_INITRD=$(now)
WORK=$(mktemp -d "${TMPDIR:-/tmp}/shieldpose-vcan.XXXXXX")
STAGE=$WORK/root
mkdir -p "$STAGE"/{bin,sbin,usr/bin,usr/sbin,usr/local/bin,proc,sys,dev,tmp,root,etc/vcan,lib/modules/vcan,scenarios}

# copy_libs BINARY: every shared library ldd lists, at the same path.
copy_libs() {
    local out lib
    out=$(ldd "$1" 2>&1) || return 0 # static: "not a dynamic executable"
    if grep -q 'not found' <<<"$out"; then die "$1: missing shared libraries: $(grep 'not found' <<<"$out" | tr -s ' \t' ' ')"; fi
    while read -r lib; do
        [[ -e $STAGE$lib ]] && continue
        mkdir -p "$STAGE$(dirname "$lib")"
        cp -L "$lib" "$STAGE$lib"
    done < <(awk '$2 == "=>" && $3 ~ /^\// { print $3 } $1 ~ /^\// { print $1 }' <<<"$out")
}

# add_binary PATH DIR: PATH as DIR/basename in the VM, with its libraries.
add_binary() {
    install -m 0755 "$1" "$STAGE/$2/$(basename "$1")"
    copy_libs "$1"
}

cp /bin/busybox "$STAGE/bin/busybox"
for b in "${CAN_UTILS[@]}"; do
    p=$(command -v "$b") || die "$b not found (can-utils)"
    add_binary "$p" usr/bin
done
for b in "${BINS[@]}"; do add_binary "$b" usr/local/bin; done
# Applet links last, so that they never shadow a real program: busybox
# --install skips names that exist. In a chroot it is one process; the loop
# is the fallback where chroot is not allowed.
if ! chroot "$STAGE" /bin/busybox --install -s 2>/dev/null; then
    while IFS= read -r applet; do
        [[ -e $STAGE/$applet || -L $STAGE/$applet ]] && continue
        mkdir -p "$STAGE/$(dirname "$applet")"
        ln -s /bin/busybox "$STAGE/$applet"
    done < <(/bin/busybox --list-full)
fi

for m in "${MODULE_ORDER[@]}"; do cp "$KDIR/modules/$m.ko" "$STAGE/lib/modules/vcan/"; done
cp -R "$SCENARIOS_DIR/." "$STAGE/scenarios/"
install -m 0755 "$HERE/init.sh" "$STAGE/init"
printf 'root:x:0:0:root:/root:/bin/sh\n' >"$STAGE/etc/passwd"
printf 'root:x:0:\n' >"$STAGE/etc/group"
printf "VCAN_MODULES='%s'\n" "${MODULE_ORDER[*]}" >"$STAGE/etc/vcan/config"
VM_LIMIT=$BOOT_BUDGET
: >"$STAGE/etc/vcan/scenarios"
for n in "${SELECTED[@]}"; do
    t=$(scenario_timeout "$n")
    printf '%s %s\n' "$n" "$t" >>"$STAGE/etc/vcan/scenarios"
    VM_LIMIT=$((VM_LIMIT + t + 5))
done
# The kernel opens /dev/console for init before anything is mounted.
mknod -m 600 "$STAGE/dev/console" c 5 1 2>/dev/null || true

# zstd -1 packs and unpacks faster than gzip, also in the guest under TCG
# (the kernel has CONFIG_RD_ZSTD); gzip is the fallback.
if command -v zstd >/dev/null; then
    INITRD=$WORK/initramfs.cpio.zst COMPRESS=(zstd -q -1 -T0 -c)
else
    INITRD=$WORK/initramfs.cpio.gz COMPRESS=(gzip -n -1 -c)
fi
# Fixed order and timestamps: the same inputs give the same archive.
find "$STAGE" -exec touch -h -d @0 {} +
(cd "$STAGE" && find . -mindepth 1 | LC_ALL=C sort | cpio -o -H newc -R 0:0 --reproducible --quiet) |
    "${COMPRESS[@]}" >"$INITRD"
INITRD_BYTES=$(stat -c %s "$INITRD")
INITRD_MIB=$(awk -v b="$INITRD_BYTES" 'BEGIN { printf "%.1f", b / 1048576 }')
PACKED=("${CAN_UTILS[@]}")
for b in "${BINS[@]}"; do PACKED+=("$(basename "$b")"); done
say "initramfs $INITRD_MIB MiB, built in $(since "$T_INITRD") s; programs: ${PACKED[*]}"
if ((KEEP)); then
    rm -rf "$OUT/initramfs" "$OUT"/initramfs.cpio.*
    cp "$INITRD" "$OUT/"
    cp -a "$STAGE" "$OUT/initramfs"
    say "kept $OUT/$(basename "$INITRD") and its tree $OUT/initramfs/"
fi

# ---- boot ------------------------------------------------------------------
CONSOLE=$OUT/console.log
rm -f "$CONSOLE" "$OUT/qemu.stderr"
READY_AT=$WORK/ready-at

# follow_console: copy the console to console.log (fd 3) and report progress.
follow_console() {
    local line
    while IFS= read -r line || [[ -n $line ]]; do
        printf '%s\n' "$line" >&3
        line=${line%$'\r'}
        case $line in
            *VCAN-READY\ *) echo "$EPOCHREALTIME" >"$READY_AT"; say "guest ready after $(since "$T_QEMU") s" ;;
            *VCAN-RESULT\ *) say "  ${line#*VCAN-RESULT }" ;;
            *VCAN-FATAL\ *) say "guest: ${line#*VCAN-FATAL }" ;;
        esac
    done
}

say "booting ${#SELECTED[@]} scenario(s) in qemu (TCG), limit ${VM_LIMIT} s"
mkfifo "$WORK/console.fifo"
T_QEMU=$(now)
follow_console <"$WORK/console.fifo" 3>"$CONSOLE" &
FOLLOW_PID=$!
timeout -k 10 "$VM_LIMIT" qemu-system-x86_64 -accel tcg -m 512 -nographic -no-reboot -nic none \
    -kernel "$KERNEL_IMAGE" -initrd "$INITRD" -append "$QEMU_APPEND" \
    </dev/null >"$WORK/console.fifo" 2>"$OUT/qemu.stderr" &
QEMU_PID=$!
QEMU_RC=0
wait "$QEMU_PID" || QEMU_RC=$?
QEMU_PID=""
T_QEMU_END=$(now)
wait "$FOLLOW_PID" || true
FOLLOW_PID=""

# ---- results ---------------------------------------------------------------
CLEAN=$WORK/console.txt
tr -d '\r' <"$CONSOLE" >"$CLEAN"
declare -A STATUS=() SECS=() NOTE=()
while read -r n st s rest; do
    STATUS[$n]=$st
    SECS[$n]=$s
    NOTE[$n]=$rest
done < <(grep -o 'VCAN-RESULT [^ ]* \(PASS\|FAIL\) [0-9.]*.*$' "$CLEAN" | cut -d' ' -f2-)

# vm_end_cause: how the VM ended, for scenarios that have no result.
vm_end_cause() {
    local panic
    panic=$(grep -o 'Kernel panic.*' "$CLEAN" | head -n 1 || true)
    if ((QEMU_RC == 124 || QEMU_RC == 137)); then
        echo "the VM exceeded its overall limit of ${VM_LIMIT} s and was killed"
    elif grep -q 'VCAN-FATAL' "$CLEAN"; then
        echo "VM setup failed: $(grep -o 'VCAN-FATAL.*' "$CLEAN" | head -n 1 | cut -d' ' -f2-)"
    elif [[ -n $panic ]]; then
        echo "the guest kernel crashed: $panic"
    elif ! grep -q 'VCAN-INIT' "$CLEAN"; then
        if ((QEMU_RC != 0)) && ! grep -q 'Booting from' "$CLEAN"; then
            echo "qemu could not start (exit $QEMU_RC): $(tail -n 5 "$OUT/qemu.stderr" | tr '\n' ' ')"
        else
            echo "the kernel never started /init (qemu exit $QEMU_RC)"
        fi
    else
        echo "the VM stopped early (qemu exit $QEMU_RC)"
    fi
}
# why_missing NAME
why_missing() {
    if grep -q "VCAN-START $1 " "$CLEAN"; then
        echo "was running when $(vm_end_cause)"
    else
        echo "never started: $(vm_end_cause)"
    fi
}

passed=0
failed=0
echo
for n in "${SELECTED[@]}"; do
    st=${STATUS[$n]:-}
    if [[ $st == PASS ]]; then
        passed=$((passed + 1))
        printf 'PASS  %-28s %7s s\n' "$n" "${SECS[$n]}"
        continue
    fi
    failed=$((failed + 1))
    if [[ $st == FAIL ]]; then
        printf 'FAIL  %-28s %7s s  (%s)\n' "$n" "${SECS[$n]}" "${NOTE[$n]}"
    else
        printf 'FAIL  %-28s       - s  (no result: %s)\n' "$n" "$(why_missing "$n")"
    fi
    # The scenario's own output, as the guest printed it.
    grep -F "VCAN-OUT $n | " "$CLEAN" | sed "s/^.*VCAN-OUT $n | /    | /" | tail -n 200 || true
done
if ((failed)) && [[ -s $OUT/qemu.stderr ]]; then
    echo "qemu stderr:"
    sed 's/^/    /' "$OUT/qemu.stderr" | tail -n 20
fi
if ((failed)) && [[ -s $CLEAN ]] && { ! grep -q 'VCAN-DONE' "$CLEAN" || grep -q 'VCAN-FATAL' "$CLEAN"; }; then
    echo "console tail ($CONSOLE):"
    tail -n 30 "$CLEAN" | sed 's/^/    /'
fi

echo
guest_up() { grep -o "VCAN-$1 [0-9.]*" "$CLEAN" | head -n 1 | cut -d' ' -f2; }
if [[ -f $READY_AT ]]; then
    read -r t_ready <"$READY_AT"
    say "boot to first scenario: $(since "$T_QEMU" "$t_ready") s (guest kernel uptime at ready: $(guest_up READY) s)"
fi
say "VM wall time $(since "$T_QEMU" "$T_QEMU_END") s; whole run $(since "$T_START") s; initramfs $INITRD_MIB MiB; kernel $KPKG $KVER"
say "console: $CONSOLE"
printf '%d passed, %d failed\n' "$passed" "$failed"
SUMMARY_PRINTED=1
((failed == 0)) || exit 1
