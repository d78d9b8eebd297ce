#!/usr/bin/env bash
# Installs what the FMU's non-host binaries are built and tested with, as far as this
# machine allows, and says per platform what it could not install:
#
#   scripts/ensure_cross_toolchains.sh [VENV_DIR]        default .venv (made by setup_venv.sh)
#
#   linux64, linux-aarch64   cargo-zigbuild + ziglang (PyPI, pinned in requirements-cross.txt,
#                            into the venv) link against glibc 2.17; rustup target
#                            aarch64-unknown-linux-gnu; Debian's qemu-user and
#                            gcc-aarch64-linux-gnu (the aarch64 sysroot qemu runs the test
#                            driver in, and its linker)
#   win64                    rustup target x86_64-pc-windows-gnu; Debian's gcc-mingw-w64-x86-64
#                            (linker) and wine (runs the test driver)
#
# Writes target/cross-toolchains.txt, one line per platform: `<platform> ok` or
# `<platform> missing <what>`. fmu-build (`--platforms all`) skips a platform whose build
# tools are missing and says so; tests/python/test_platforms.py reads this file, requires
# the binaries and runs of every platform marked ok, and skips the others with the reason.
# Exit code 0 unless something that was there to install failed halfway: a machine without
# root, apt-get or network still runs the rest of the suite.
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."
venv=${1:-.venv}
status_file=target/cross-toolchains.txt
mkdir -p target

say() { echo "cross-toolchains: $*"; }

# --- Debian packages -------------------------------------------------------------------
apt_packages=(gcc-mingw-w64-x86-64 binutils-mingw-w64-x86-64 wine wine64 qemu-user
              gcc-aarch64-linux-gnu libc6-dev-arm64-cross)
deb_installed() {
    dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed"
}
missing_debs=()
if command -v dpkg-query >/dev/null 2>&1; then
    for p in "${apt_packages[@]}"; do
        deb_installed "$p" || missing_debs+=("$p")
    done
    if [ ${#missing_debs[@]} -eq 0 ]; then
        say "Debian packages present: ${apt_packages[*]}."
    elif [ "$(id -u)" -ne 0 ] || ! command -v apt-get >/dev/null 2>&1; then
        say "not root or no apt-get: cannot install ${missing_debs[*]}."
    else
        export DEBIAN_FRONTEND=noninteractive
        say "installing ${missing_debs[*]} with apt-get."
        if ! apt-get install -y -q --no-install-recommends "${missing_debs[@]}"; then
            say "install failed with the current package lists; running apt-get update once."
            apt-get update -q || say "apt-get update failed."
            apt-get install -y -q --no-install-recommends "${missing_debs[@]}" \
                || say "apt-get install failed: ${missing_debs[*]} stay missing."
        fi
    fi
else
    say "not a Debian system (no dpkg-query): install mingw-w64, wine, qemu-user and an aarch64 cross gcc by hand."
fi

# --- Rust targets ------------------------------------------------------------------------
rust_target_ok() {
    local dir
    dir=$(rustc --print target-libdir --target "$1" 2>/dev/null) || return 1
    compgen -G "$dir/libstd-*.rlib" >/dev/null
}
for t in x86_64-pc-windows-gnu aarch64-unknown-linux-gnu; do
    if rust_target_ok "$t"; then
        continue
    elif command -v rustup >/dev/null 2>&1; then
        say "rustup target add $t"
        rustup target add "$t" || say "rustup could not add $t."
    else
        say "no rustup: the Rust standard library for $t cannot be installed here."
    fi
done

# --- cargo-zigbuild and zig from PyPI, into the venv --------------------------------------
zig_ok() {
    [ -x "$venv/bin/cargo-zigbuild" ] && "$venv/bin/python" -m ziglang version >/dev/null 2>&1
}
pins_installed() {
    local frozen pin
    frozen=$("$venv/bin/python" -m pip freeze --disable-pip-version-check 2>/dev/null) || return 1
    while read -r pin; do
        case "$pin" in ''|'#'*) continue ;; esac
        grep -qixF -- "$pin" <<<"$frozen" || return 1
    done <requirements-cross.txt
}
if [ ! -x "$venv/bin/python" ]; then
    say "no venv at $venv (scripts/setup_venv.sh makes it): cargo-zigbuild and ziglang not installed."
elif zig_ok && pins_installed; then
    say "cargo-zigbuild and ziglang present in $venv."
else
    say "installing requirements-cross.txt into $venv."
    # `python -m pip`, not `$venv/bin/pip`: the script's shebang may name another venv when
    # the venv was copied.
    "$venv/bin/python" -m pip install --no-input --quiet --disable-pip-version-check \
        -r requirements-cross.txt || say "pip could not install requirements-cross.txt."
fi

# --- per platform: what is there ----------------------------------------------------------
have() { command -v "$1" >/dev/null 2>&1; }
platform_status() {
    local missing=()
    case "$1" in
        linux64)
            zig_ok || missing+=("cargo-zigbuild/ziglang in $venv") ;;
        win64)
            rust_target_ok x86_64-pc-windows-gnu || missing+=("rust target x86_64-pc-windows-gnu")
            have x86_64-w64-mingw32-gcc || missing+=("x86_64-w64-mingw32-gcc (gcc-mingw-w64-x86-64)")
            have wine || missing+=("wine") ;;
        linux-aarch64)
            rust_target_ok aarch64-unknown-linux-gnu || missing+=("rust target aarch64-unknown-linux-gnu")
            zig_ok || missing+=("cargo-zigbuild/ziglang in $venv")
            have aarch64-linux-gnu-gcc || missing+=("aarch64-linux-gnu-gcc (gcc-aarch64-linux-gnu)")
            have qemu-aarch64 || missing+=("qemu-aarch64 (qemu-user)")
            [ -e /usr/aarch64-linux-gnu/lib/ld-linux-aarch64.so.1 ] \
                || missing+=("/usr/aarch64-linux-gnu (libc6-arm64-cross)") ;;
    esac
    if [ ${#missing[@]} -eq 0 ]; then
        echo "$1 ok"
    else
        local IFS=", "
        echo "$1 missing ${missing[*]}"
    fi
}
: >"$status_file.partial"
for p in linux64 win64 linux-aarch64; do
    line=$(platform_status "$p")
    echo "$line" >>"$status_file.partial"
    case "$line" in
        *" ok") say "$p: ready to build and test." ;;
        *) say "$p: SKIPPED — ${line#"$p missing "} (fmu-build and the tests will say so)." ;;
    esac
done
mv "$status_file.partial" "$status_file"
say "darwin64: not built — zig's Mach-O linker drops the cdylib's export list (docs/fmu.md, Platforms)."
