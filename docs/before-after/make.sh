#!/usr/bin/env bash
# Makes the before/after figures of docs/before-after/README.md: the same runs with gpusweep as
# of commit BEFORE (the start of the figures work, 447dca8) and as of the working tree, the
# pictures copied side by side as NAME-before.png / NAME-after.png. The old version is built in
# a temporary git worktree with its own target folder (a few minutes on 2 cores).
#
#   bash docs/before-after/make.sh [BEFORE]
set -euo pipefail
cd "$(dirname "$0")/../.."
here=docs/before-after
before=${1:-447dca8}
work=$(mktemp -d)
trap 'git worktree remove --force "$work/src" >/dev/null 2>&1 || true; rm -rf "$work"' EXIT
git worktree add --detach "$work/src" "$before" >/dev/null
(cd "$work/src" && CARGO_TARGET_DIR="$work/target" cargo build --release --quiet)
cargo build --release --quiet
old="$work/target/release/gpusweep"
new=target/release/gpusweep
paper=configs/paper-like.toml

run() { # run VERSION NAME ARGS…: one run into $work/VERSION/NAME
    local bin=$1 tag=$2 name=$3
    shift 3
    "$bin" "$@" --quiet --force --out "$work/$tag/$name"
}
for v in before after; do
    bin=$old
    [ "$v" = after ] && bin=$new
    run "$bin" "$v" paper --config "$paper" --speeds 1700:2500:10 --backend cpu
    run "$bin" "$v" default --speeds 1700:2500:0.5 --backend cpu
    run "$bin" "$v" map map --config "$paper" --speeds 1700:2500:40 --param gamma=5e-6..40e-6:8 \
        --transient-revs 300 --record-revs 100 --backend cpu
    run "$bin" "$v" orbit orbit --config "$paper" --speed 2060
    run "$bin" "$v" basin basin --speed 2400 --x x_p=-80e-6..20e-6:48 --y y_p=-60e-6..40e-6:48 \
        --backend cpu
done
for pair in paper/bifurcation default/bifurcation paper/waterfall map/map_motion map/map_amplitude \
    orbit/spectrum orbit/time_history orbit/contact_force basin/basin; do
    name=${pair//\//-}
    cp "$work/before/$pair.png" "$here/$name-before.png"
    cp "$work/after/$pair.png" "$here/$name-after.png"
done
cp "$work/after/paper/double_sections.png" "$here/paper-double_sections-after.png"
echo "before/after figures written to $here (before: $before, after: $(git rev-parse --short HEAD))"
