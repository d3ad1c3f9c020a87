#!/usr/bin/env bash
# Writes the committed frame traces (traces/frames/, or $1): one frame of the built-in head
# phantom at 64³ for each listed variant, with pwarp's native image beside each trace so that
# `make run` can check the simulated image against it.  Deterministic: regenerating gives
# byte-identical files (tests/e2e_frames.sh checks that).  Usage: tools/gen-frames.sh [DIR]
set -eu
BIN=${BIN:-bin}
out=${1:-traces/frames}
mkdir -p "$out"
common=(--volume phantom:head --size 64 --view 30,20,10)
# name                      options
frames=(
    "head64_wz_1k           --alg wz --pes 1024"
    "head64_wt_1k           --alg wt --pes 1024"
    "head64_wt_16k          --alg wt --pes 16384"
)
# Octree variants, once the generator supports them (pwarp exits 2 for a variant it cannot
# write yet; such frames are skipped with a note).
frames+=(
    "head64_wto_t10_none_4k    --alg wto --threshold 10 --lb none --pes 4096"
    "head64_wto_t10_static_4k  --alg wto --threshold 10 --lb static --pes 4096"
    "head64_wto_t10_dynamic_4k --alg wto --threshold 10 --lb dynamic --pes 4096"
    "head64_wt_precomp_4k      --alg wt --precomposite --pes 4096"
)
# (the variants listed are the committed set; add a line here and run `make traces`)
for f in "${frames[@]}"; do
    read -r name opts <<<"$f"
    # shellcheck disable=SC2086
    if ! "$BIN/pwarp" "${common[@]}" $opts -o "$out/$name" >/dev/null 2>"$out/.log"; then
        echo "gen-frames: $name skipped: $(tail -1 "$out/.log")" >&2
        rm -f "$out/$name".*
        continue
    fi
    rm -f "$out/$name.json" "$out/$name".lb_*.png   # host timings; not needed to run
done
rm -f "$out/.log"
