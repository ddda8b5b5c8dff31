#!/usr/bin/env bash
# Before/after contact sheets of issue 10's diagonal fold, quarter fold (half fold, then
# PP_c quarter fold) and two-corner drop, as in docs/physics.md:
#   bash scripts/contact-sheets.sh [OUT_DIR]      (default docs/img/issue10)
# "before" is the solver with the settings before the crease work (every near-neighbour
# self-contact skipped, 0.5 mm sleep radius, no fold shortening) and the 100 m/N bending
# of that time, "after" the defaults.
# Each scenario runs closed-loop (examples/scenarios.rs), its hands are saved as a trace,
# `clothtool simulate --trace` replays it (interpolated at the solver's steps, so the
# replay's figures differ a little from the scenario table's) and `clothtool render`
# draws 8 frames spread over the recording.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-docs/img/issue10}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir -p "$out"
cargo build -q --release --bin clothtool --example scenarios
bin=target/release/clothtool
ex=target/release/examples/scenarios
names=(diagonal_fold fo_h_to_fo_h2_pp_c lift_and_drop)
"$ex" --save-traces "$work/after" "${names[@]}" >/dev/null
"$ex" --save-traces "$work/before" --crease-reach off --sleep-radius 0.0005 \
    --fold-shortening off --bend-compliance 100 "${names[@]}" >/dev/null
printf '[params]\nsleep_radius = 0.0005\n[params.material]\nfold_shortening = false\nbend_compliance = 100.0\n[params.contact]\ncrease_reach = 1000.0\n' >"$work/before.toml"
: >"$work/after.toml"
for v in before after; do
    for s in "${names[@]}"; do
        echo "== $v $s"
        "$bin" simulate -q --trace "$work/$v/$s.jsonl" --scene "$work/$v.toml" \
            --out "$work/$v-$s.xml" 2>&1 | grep -E "at the end|warning" || true
        "$bin" render -q "$work/$v-$s.xml" --out "$out/$v-$s.png" --size 400x225 \
            --sheet-frames 8 --sheet-columns 4
    done
done
