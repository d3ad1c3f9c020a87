#!/usr/bin/env bash
# make run: runs the simulator on every trace in traces/ and traces/frames/ (or the one given
# as TRACE) and prints one table: trace, PEs, algorithm, threshold, balancing, simulated ms,
# Mvoxels/s, SIMD efficiency, share of time in the pps / warp / composite / balance regions,
# router rounds, host seconds, and for rendered frames the largest pixel difference against
# pwarp's native image.  Images, stats and profiles go to out/run/.  Public tools only.
set -u
BIN=${BIN:-bin}
OUT=${OUT:-out/run}
mkdir -p "$OUT"
if [ -n "${TRACE:-}" ]; then
    traces=("$TRACE")
else
    shopt -s nullglob
    traces=(traces/*.trace traces/frames/*.trace)
fi
# num KEY FILE: first numeric value of "KEY": in FILE
num() { grep -o "\"$1\": [0-9.e+-]*" "$2" | head -1 | sed 's/.*: //'; }
# meta KEY TRACE: a .meta value
meta() { grep -o "^\.meta.* $1=[^ ]*" "$2" | head -1 | sed "s/.* $1=//; s/\"//g"; }
# region share NAME FILE
share() {
    local c
    c=$(grep -o "{\"name\": \"$1\", \"entries\": [0-9]*, \"cycles\": [0-9]*" "$2" | head -1 | sed 's/.*"cycles": //')
    awk -v c="${c:-0}" -v t="$3" 'BEGIN { if (c == 0 || t == 0) printf "-"; else printf "%.1f%%", 100 * c / t }'
}

printf '%-34s %6s %-4s %4s %-8s %10s %8s %6s %6s %6s %6s %6s %8s %7s %s\n' \
    trace PEs alg thr lb "sim ms" Mvox/s SIMD pps warp comp bal rounds host_s "vs native"
status=0
for tr in "${traces[@]}"; do
    name=$(basename "$tr" .trace)
    st="$OUT/$name.stats.json"
    img=()
    grep -q '^\.output' "$tr" && img=(--image "$OUT/$name.sim.png")
    rc=0
    "$BIN/mp2sim" "$tr" --quiet --stats "$st" --profile "$OUT/$name.prof" "${img[@]}" \
        2>"$OUT/$name.err" || rc=$?
    if [ "$rc" -ne 0 ]; then
        if grep -q '^; expect-fault' "$tr" && [ "$rc" -eq 3 ]; then
            printf '%-34s %s\n' "$name" "(simulated fault, as the trace expects: $(head -1 "$OUT/$name.err" | cut -c1-70))"
        else
            printf '%-34s %s\n' "$name" "FAILED (exit $rc): $(head -1 "$OUT/$name.err")"
            status=1
        fi
        continue
    fi
    cyc=$(num cycles "$st")
    alg=$(meta alg "$tr"); thr=$(meta threshold "$tr"); lb=$(meta lb "$tr")
    [ "$lb" = static-preprocess ] && lb=preproc
    vs=-
    native=${tr%.trace}.native.png
    if [ ${#img[@]} -gt 0 ] && [ -f "$native" ]; then
        if "$BIN/tinspect" imgdiff "$OUT/$name.sim.png" "$native" >"$OUT/$name.diff"; then
            vs="max $(sed 's/.*max |a-b| = \([0-9]*\).*/\1/' "$OUT/$name.diff") ok"
        else
            vs="DIFFERENT: $(cat "$OUT/$name.diff")"
            status=1
        fi
    fi
    printf '%-34s %6s %-4s %4s %-8s %10.3f %8.2f %6.3f %6s %6s %6s %6s %8s %7.2f %s\n' \
        "$name" "$(num pes "$st")" "${alg:--}" "${thr:--}" "${lb:--}" "$(num ms "$st")" \
        "$(num mvoxels_per_s "$st")" "$(num simd_efficiency "$st")" \
        "$(share pps "$st" "$cyc")" "$(share warp "$st" "$cyc")" "$(share composite "$st" "$cyc")" \
        "$(share balance "$st" "$cyc")" "$(num router_rounds "$st")" "$(num seconds "$st")" "$vs"
done
echo "images, stats and profiles: $OUT/"
exit $status
