#!/usr/bin/env bash
# The project's whole test suite, from a fresh machine (run from anywhere, as root or not):
#
#   ./test.sh                 everything: system package, venv, cross toolchains, fmt, clippy,
#                             cargo doc, FMU build for every platform, cargo test, Python tests
#                             against the FMU in fmpy, fmutool and libcosim, and of the win64
#                             and linux-aarch64 binaries under Wine and qemu-user
#   ./test.sh -- -k slave     the same, passing the arguments after `--` to pytest
#   SKIP_RUST_CHECKS=1 ./test.sh   skip fmt, clippy, cargo doc and running cargo test (quick
#                             Python iteration; the FMUs, the CLI and the tests are still
#                             rebuilt when their sources changed)
#
# Reruns are fast: the venv is reused while requirements-test.txt is unchanged, and cargo only
# rebuilds what changed. Any failure stops the script with a non-zero exit code.
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")"

pytest_args=()
while [ $# -gt 0 ]; do
    case "$1" in
        --) shift; pytest_args=("$@"); break ;;
        -h|--help) sed -n '2,14p' "$0"; exit 0 ;;
        *) echo "test.sh: unknown argument '$1' (pytest arguments go after --)" >&2; exit 2 ;;
    esac
done

current=""
timings=()
t_section=$SECONDS
t_all=$SECONDS
section() {
    if [ -n "$current" ]; then
        timings+=("$(printf '%-28s %5d s' "$current" $((SECONDS - t_section)))")
    fi
    current="$1"
    t_section=$SECONDS
    printf '\n========== %s ==========\n' "$1"
}
on_exit() {
    local rc=$?
    if [ -n "${setup_pid:-}" ]; then
        # A check failed while the setup was running: let apt and pip finish rather than
        # leave a half-installed package behind.
        wait "$setup_pid" || true
    fi
    if [ -n "$current" ]; then
        timings+=("$(printf '%-28s %5d s' "$current" $((SECONDS - t_section)))")
    fi
    printf '\n========== summary ==========\n'
    printf '%s\n' "${timings[@]}"
    if [ "$rc" -eq 0 ]; then
        printf 'test.sh: all steps passed in %d s\n' $((SECONDS - t_all))
    else
        printf 'test.sh: FAILED in step "%s" (exit code %d) after %d s\n' "$current" "$rc" $((SECONDS - t_all)) >&2
    fi
}
trap on_exit EXIT

# Keep cargo's output plain in CI logs; both cores are used by default.
export CARGO_TERM_COLOR=${CARGO_TERM_COLOR:-never}

# The setup: the system package, the venv, the cross toolchains. ensure_cross_toolchains.sh
# installs what it can and writes target/cross-toolchains.txt; a platform it cannot set up is
# named in its output, skipped by fmu-build with the reason, and skipped by the platform tests.
# All three wait on the network and the disk (apt, pip, rustup), not on the processor, so they
# run in the background of fmt, clippy and cargo doc, which need none of them; their output
# is printed, in order, once they are done. (They run one after the other: apt holds a lock.)
setup() {
    echo "--- system packages (libtbb12)"
    scripts/ensure_libtbb12.sh
    echo "--- python venv"
    scripts/setup_venv.sh .venv requirements-test.txt
    echo "--- cross toolchains (win64, linux-aarch64, glibc 2.17)"
    scripts/ensure_cross_toolchains.sh .venv
}
setup_pid=""
finish_setup() {
    local rc=0
    wait "$setup_pid" || rc=$?
    setup_pid=""
    cat target/setup.log
    if [ "$rc" -ne 0 ]; then
        echo "test.sh: the setup failed (exit code $rc); its output is above" >&2
        exit "$rc"
    fi
}

if [ "${SKIP_RUST_CHECKS:-0}" = 1 ]; then
    section "setup (libtbb12, python venv, cross toolchains)"
    setup
else
    mkdir -p target
    setup > target/setup.log 2>&1 &
    setup_pid=$!

    section "cargo fmt --check"
    # rustfmt colours its diff even into a pipe; keep CI logs free of escape codes.
    fmt_color=never
    [ -t 1 ] && fmt_color=auto
    cargo fmt --all -- --check --color "$fmt_color"

    section "cargo clippy"
    cargo clippy --workspace --all-targets -- -D warnings

    section "cargo doc"
    # Broken intra-doc links and other rustdoc warnings fail the run. Same (dev) profile as
    # clippy just above, so the dependencies' metadata is reused; a --release doc build would
    # check every dependency again.
    RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps

    section "setup (libtbb12, python venv, cross toolchains; ran in the background)"
    finish_setup
fi

section "cargo build (release: binaries, tests, examples)"
# One build for everything below: with the tests selected, cargo unifies the dependencies'
# features over the whole workspace and its dev-dependencies, so fmu-build, the CLI and the
# test executables share one build of each crate (separate `cargo run -p fmu-build`,
# `cargo build --bin gearpair` and `cargo test` calls select other packages and get other
# feature sets). Compiling the test set is most of this step's time.
cargo test --workspace --release --no-run
cargo build --workspace --release --bins --tests

# Before `cargo test`: a Rust integration test loads the packaged FMU.
section "build FMUs (every platform)"
# Every platform whose tools are installed (linux64 against glibc 2.17, win64,
# linux-aarch64); fmu-build names each platform it skips and why. The binary just built is
# what `cargo run --release -p fmu-build -- --platforms all` runs.
target/release/fmu-build --platforms all
for fmu in SpurGearPair SpurGearPair-fmi3 TorsionalShaft Motor Load; do
    if [ ! -f "target/fmu/$fmu.fmu" ]; then
        echo "test.sh: fmu-build finished but target/fmu/$fmu.fmu does not exist" >&2
        exit 1
    fi
done

if [ "${SKIP_RUST_CHECKS:-0}" != 1 ]; then
    section "cargo test"
    # Built above (--release: the same build as fmu-build's and the CLI's; a debug build
    # would compile everything again): this only runs the tests.
    cargo test --workspace --release
fi

section "pytest tests/python"
# Two workers (pytest-xdist), a test file each at a time: most tests wait on one process (an
# FMU in fmpy, Wine, qemu, the CLI) and leave the second core idle. `--dist loadfile` keeps a
# file's tests and its module fixtures (one Wine prefix, one Dask cluster) on one worker.
.venv/bin/python -m pytest tests/python -n 2 --dist loadfile "${pytest_args[@]}"
