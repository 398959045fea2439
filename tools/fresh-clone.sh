#!/usr/bin/env bash
# A new user's first run, checked: the committed tree cloned into a temporary folder, uv installed
# from tools/uv.txt, the environment built from uv.lock with no package cache (neither pip's nor
# uv's, so every wheel is downloaded), then `make demo` and the lock's own tests in that clone.
# Prints the time of each step; exits non-zero if any step fails. `--keep` leaves the clone.
#
#   bash tools/fresh-clone.sh [--keep]      (or: make fresh-clone)
set -euo pipefail
keep=0
[ "${1:-}" = "--keep" ] && keep=1
src=$(git -C "$(dirname "$0")/.." rev-parse --show-toplevel)
work=$(mktemp -d "${TMPDIR:-/tmp}/quadprobe-fresh.XXXXXX")
if [ "$keep" -eq 0 ]; then
    trap 'rm -rf "$work"' EXIT
fi
if [ -n "$(git -C "$src" status --porcelain --untracked-files=no)" ]; then
    echo "fresh-clone: note: uncommitted changes in $src are not part of the check" >&2
fi
export UV_NO_CACHE=1 PIP_NO_CACHE_DIR=1
unset VIRTUAL_ENV

total=0
step() {
    local name=$1
    shift
    local t0 t1
    t0=$(date +%s.%N)
    if ! "$@" > "$work/step.log" 2>&1; then
        echo "fresh-clone: '$name' failed; its output:" >&2
        tail -n 40 "$work/step.log" >&2
        exit 1
    fi
    t1=$(date +%s.%N)
    local dt
    dt=$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.1f", b - a }')
    total=$(awk -v a="$total" -v b="$dt" 'BEGIN { printf "%.1f", a + b }')
    printf '  %-44s %6s s\n' "$name" "$dt"
}

echo "fresh-clone: $(git -C "$src" rev-parse --short HEAD) into $work (no package cache)"
step "git clone" git clone --quiet "$src" "$work/quadprobe"
cd "$work/quadprobe"
step "uv from tools/uv.txt (a venv and pip)" make --no-print-directory .tools/bin/uv
step "the environment from uv.lock (uv sync)" make --no-print-directory venv
step "make demo" make --no-print-directory demo
for f in demo-output/analysis/report.md demo-output/data/sub-SIM01_ses-1_task-grid.csv \
    demo-output/preview/report.md; do
    [ -s "$f" ] || { echo "fresh-clone: make demo wrote no $f" >&2; exit 1; }
done
step "the lock's tests (tests/test_lock.py)" .venv/bin/python -m pytest -q -p no:cacheprovider \
    tests/test_lock.py
printf '  %-44s %6s s\n' "in all" "$total"
[ "$keep" -eq 1 ] && echo "fresh-clone: kept $work/quadprobe"
echo "fresh-clone: passed"
