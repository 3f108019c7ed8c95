#!/usr/bin/env bash
# Runs the CAN suite on vcan: the bus tests (bridge/tests/vcan.rs, on vcan0: the bridge with simulated ECUs,
# and can-utils' canplayer replaying a log the bridge wrote, read back by candump -L) and the hardware-in-the-loop
# runs (tests/hil.rs: the release `auvtb` with bridges and simulated ECUs on vcan1..vcan5, in real time).
#
# Where the host kernel has vcan it runs directly. Otherwise (CI machines have no AF_CAN at all) it boots
# Debian's stock kernel in QEMU (TCG) with an initramfs holding busybox, the host-built binaries (debug
# info stripped) with the shared libraries `ldd` lists, the configs, and the can, can-raw, can-dev, vcan
# modules; /init creates vcan0..vcan5, runs both tests and prints a verdict line on the serial console,
# which this script reads back.
#
# Fails if the suite failed or did not run. Installs what it needs with apt-get (can-utils, qemu-system-x86,
# busybox-static, cpio; the kernel with `apt-get download`) into ~/.cache/auv-testbed/qemu.
# Environment: CARGO_TARGET_DIR, AUVTB_QEMU_CACHE (cache dir), AUVTB_QEMU_TIMEOUT (seconds, default 300),
# AUVTB_VCAN_MODE=qemu|host|auto (default auto).
set -euo pipefail
cd "$(dirname "$0")/../.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/auv-testbed/target}"
CACHE="${AUVTB_QEMU_CACHE:-$HOME/.cache/auv-testbed/qemu}"
TIMEOUT="${AUVTB_QEMU_TIMEOUT:-600}"
MODE="${AUVTB_VCAN_MODE:-auto}"
VERDICT="AUVTB-VCAN-RESULT"
t0=$(date +%s)

say() { echo "== vcan: $*"; }
die() { echo "vcan: error: $*" >&2; exit 1; }

# Built with the workspace's feature set (`--workspace`, as `cargo test --workspace` builds): a `-p auv-bridge`
# build unifies features differently, rebuilds shared dependencies, and the next workspace build rebuilds
# them back.
say "building the vcan test binary"
json=$(cargo test --workspace --test vcan --no-run --locked --message-format=json)
bin=$(printf '%s\n' "$json" | grep '"reason":"compiler-artifact"' | grep '"name":"vcan"' |
    sed -n 's/.*"executable":"\([^"]*\)".*/\1/p' | tail -n 1)
[ -n "$bin" ] && [ -x "$bin" ] || die "cannot find the vcan test executable in cargo's output"
say "test binary: $bin"
say "building the HIL test binary and the release auvtb"
json=$(cargo test --workspace --test hil --no-run --locked --message-format=json)
hil_bin=$(printf '%s\n' "$json" | grep '"reason":"compiler-artifact"' | grep '"name":"hil"' |
    sed -n 's/.*"executable":"\([^"]*\)".*/\1/p' | tail -n 1)
[ -n "$hil_bin" ] && [ -x "$hil_bin" ] || die "cannot find the hil test executable in cargo's output"
# The guest's `auvtb` is the release build: the dev-profile binary (its root crate unoptimised) was tried and
# failed the real-time HIL runs under TCG on a loaded host (118 deadline misses in 200 steps, J_x 640 vs 2.5),
# where the release binary holds the schedule.
cargo build --release --locked --bin auvtb
auvtb_bin="$CARGO_TARGET_DIR/release/auvtb"
[ -x "$auvtb_bin" ] || die "no release auvtb at $auvtb_bin"

host_vcan() {
    [ "$(id -u)" = 0 ] || return 1
    command -v ip >/dev/null || return 1
    modprobe vcan 2>/dev/null || true
    for i in 0 1 2 3 4 5; do
        if ! ip link show vcan$i >/dev/null 2>&1; then
            ip link add dev vcan$i type vcan 2>/dev/null || return 1
        fi
        ip link set vcan$i up 2>/dev/null || return 1
    done
}

# can-utils: canplayer and candump, for the replay test (in the guest too: copied into the initramfs).
SUDO=""
[ "$(id -u)" = 0 ] || SUDO="sudo"
APT_UPDATED=""
apt_update() { [ -n "$APT_UPDATED" ] || { $SUDO apt-get update -qq; APT_UPDATED=1; }; }
if ! command -v canplayer >/dev/null || ! command -v candump >/dev/null; then
    say "installing can-utils"
    apt_update
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends can-utils >/dev/null
fi
canplayer_bin=$(command -v canplayer) || die "no canplayer after installing can-utils"
candump_bin=$(command -v candump) || die "no candump after installing can-utils"

if [ "$MODE" != qemu ] && host_vcan; then
    say "host has vcan0..vcan5: running directly"
    AUVTB_VCAN=vcan0 "$bin" --include-ignored --nocapture --test-threads=1
    AUVTB_VCAN=1 AUVTB_BIN="$auvtb_bin" "$hil_bin" --include-ignored --nocapture --test-threads=1
    say "PASS (host vcan, $(($(date +%s) - t0)) s)"
    exit 0
fi
[ "$MODE" = host ] && die "AUVTB_VCAN_MODE=host but the host has no vcan"

# --- tools ---
need=()
command -v qemu-system-x86_64 >/dev/null || need+=(qemu-system-x86)
dpkg -s busybox-static >/dev/null 2>&1 || need+=(busybox-static)
command -v cpio >/dev/null || need+=(cpio)
if [ ${#need[@]} -gt 0 ]; then
    say "installing ${need[*]}"
    apt_update
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null
fi
BUSYBOX=/bin/busybox
if ldd "$BUSYBOX" >/dev/null 2>&1; then die "$BUSYBOX is dynamically linked (install busybox-static)"; fi

# --- kernel ---
mkdir -p "$CACHE"
kpkg=$(apt-cache depends linux-image-amd64 2>/dev/null | sed -n 's/^ *Depends: \(linux-image-[^ ]*-amd64\)$/\1/p' | head -n 1)
if [ -z "$kpkg" ]; then
    apt_update
    kpkg=$(apt-cache depends linux-image-amd64 | sed -n 's/^ *Depends: \(linux-image-[^ ]*-amd64\)$/\1/p' | head -n 1)
fi
[ -n "$kpkg" ] || die "cannot resolve the kernel package from linux-image-amd64"
kdir="$CACHE/$kpkg"
if [ ! -d "$kdir/boot" ]; then
    deb=$(ls "$CACHE"/"$kpkg"_*.deb 2>/dev/null | head -n 1 || true)
    if [ -z "$deb" ]; then
        say "downloading $kpkg"
        (cd "$CACHE" && apt-get download "$kpkg" 2>&1 | grep -v "^W: Download is performed unsandboxed" || true)
        deb=$(ls "$CACHE"/"$kpkg"_*.deb 2>/dev/null | head -n 1 || true)
        [ -n "$deb" ] || die "apt-get download $kpkg failed"
    fi
    rm -rf "$kdir.tmp" && dpkg-deb -x "$deb" "$kdir.tmp" && mv "$kdir.tmp" "$kdir"
fi
vmlinuz=$(ls "$kdir"/boot/vmlinuz-* | head -n 1)
moddir=$(ls -d "$kdir"/lib/modules/*/kernel 2>/dev/null || ls -d "$kdir"/usr/lib/modules/*/kernel)
say "kernel $(basename "$vmlinuz")"

# --- initramfs ---
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
root="$work/root"
mkdir -p "$root"/{bin,dev,proc,sys,tmp,mod}
cp "$BUSYBOX" "$root/bin/busybox"
for m in net/can/can net/can/can-raw drivers/net/can/dev/can-dev drivers/net/can/vcan; do
    name=$(basename "$m")
    if [ -f "$moddir/$m.ko" ]; then
        cp "$moddir/$m.ko" "$root/mod/$name.ko"
    elif [ -f "$moddir/$m.ko.xz" ]; then
        xz -dc "$moddir/$m.ko.xz" >"$root/mod/$name.ko"
    elif [ -f "$moddir/$m.ko.zst" ]; then
        zstd -qdc "$moddir/$m.ko.zst" >"$root/mod/$name.ko"
    else
        die "module $m not found in $moddir"
    fi
done
strip_to() { objcopy --strip-debug "$1" "$2" 2>/dev/null || cp "$1" "$2"; }
strip_to "$bin" "$root/bin/vcan-test"
strip_to "$hil_bin" "$root/bin/hil-test"
strip_to "$auvtb_bin" "$root/bin/auvtb"
cp "$canplayer_bin" "$root/bin/canplayer"
cp "$candump_bin" "$root/bin/candump"
mkdir -p "$root/repo"
cp -r configs "$root/repo/"
# The shared libraries the binaries need, at the same paths (the dynamic loader included).
for lib in $( (ldd "$bin"; ldd "$hil_bin"; ldd "$auvtb_bin"; ldd "$canplayer_bin"; ldd "$candump_bin") | grep -o '/[^ ]*' | sort -u); do
    cp -L --parents "$lib" "$root/"
done
cat >"$root/init" <<EOF
#!/bin/busybox sh
/bin/busybox --install -s /bin
export PATH=/bin
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev
ok=1
for m in can can-raw can-dev vcan; do insmod /mod/\$m.ko || { echo "insmod \$m failed"; ok=0; }; done
ip link set lo up
for i in 0 1 2 3 4 5; do
    ip link add dev vcan\$i type vcan && ip link set vcan\$i up || { echo "cannot create vcan\$i"; ok=0; }
done
if [ \$ok = 1 ]; then
    cd /tmp
    bus=0; hil=0
    if AUVTB_VCAN=vcan0 AUVTB_CANDUMP_LOG=/tmp/candump.log RUST_BACKTRACE=1 /bin/vcan-test --include-ignored --nocapture --test-threads=1; then
        echo "candump log (first lines):"; head -n 5 /tmp/candump.log
        bus=1
    fi
    if AUVTB_VCAN=1 AUVTB_BIN=/bin/auvtb AUVTB_REPO=/repo RUST_BACKTRACE=1 /bin/hil-test --include-ignored --nocapture --test-threads=1; then
        hil=1
    fi
    echo "bus test: \$bus, HIL runs: \$hil (1 = passed)"
    if [ \$bus = 1 ] && [ \$hil = 1 ]; then echo "$VERDICT: PASS"; else echo "$VERDICT: FAIL"; fi
else
    echo "$VERDICT: FAIL"
fi
poweroff -f
EOF
chmod +x "$root/init"
(cd "$root" && find . | cpio -o -H newc --quiet | gzip -1) >"$work/initrd.gz"
say "initramfs $(du -h "$work/initrd.gz" | cut -f1); booting QEMU (TCG, timeout ${TIMEOUT} s)"

out="$work/console.txt"
tq=$(date +%s)
# One boot, watched: returns QEMU's exit code, or 124 on the timeout, or 125 when the guest kernel reports a
# soft lockup. Once (2026-12-17, one boot in about ten) both emulated CPUs spun in the guest kernel for the
# rest of the timeout, a few seconds into a HIL run; the guest then never recovers, so the boot is stopped
# at once and, that one case only, made once more. A test failure or a hang of any other kind is not retried.
#
# The guest's HIL runs are real time, so the emulator runs at a raised priority (nice -10, as a real-time
# rig would run its loop): on a host loaded on both cores (`yes` x2) at equal priority, the guest got about a
# third of the CPU, the nominal HIL run missed 44 deadlines and its J_x was 48 % above the simulated
# actuators'. Without the privilege, nice warns and QEMU runs at normal priority.
boot() {
    : >"$out"
    nice -n -10 qemu-system-x86_64 -accel tcg -smp 2 -m 2048 -nographic -no-reboot \
        -kernel "$vmlinuz" -initrd "$work/initrd.gz" -append "console=ttyS0 quiet panic=-1" </dev/null >"$out" 2>&1 &
    local pid=$! start
    start=$(date +%s)
    while kill -0 "$pid" 2>/dev/null; do
        if grep -q "soft lockup" "$out"; then
            kill "$pid" 2>/dev/null; wait "$pid" 2>/dev/null
            return 125
        fi
        if [ $(($(date +%s) - start)) -ge "$TIMEOUT" ]; then
            kill "$pid" 2>/dev/null; wait "$pid" 2>/dev/null
            return 124
        fi
        sleep 2
    done
    wait "$pid"
}
set +e
boot
qrc=$?
if [ "$qrc" = 125 ]; then
    say "the guest kernel reported a soft lockup (emulated CPUs stuck, console below); booting once more"
    sed -e 's/\x1b\[[0-9;?]*[a-zA-Z]//g' "$out" | tr -d '\r' | grep -e 'soft lockup' -e '^test ' | head -n 5 || true
    boot
    qrc=$?
    [ "$qrc" = 125 ] && { set -e; die "the guest kernel reported a soft lockup on two boots in a row"; }
fi
set -e
# The console, without the firmware's screen-control noise.
sed -e 's/\x1b\[[0-9;?]*[a-zA-Z]//g' -e 's/\x1bc//g' "$out" | tr -d '\r' | grep -v -e '^SeaBIOS' -e '^iPXE' -e '^Press Ctrl-B' -e '^Booting from' -e '^$' || true
say "QEMU exited with $qrc after $(($(date +%s) - tq)) s (total $(($(date +%s) - t0)) s)"
if grep -q "$VERDICT: PASS" "$out"; then
    say "PASS"
    exit 0
elif grep -q "$VERDICT: FAIL" "$out"; then
    die "the vcan suite failed in the QEMU guest"
else
    die "the vcan suite did not run (no verdict on the console; QEMU exit $qrc)"
fi
