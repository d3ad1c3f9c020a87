#!/usr/bin/env bash
# make explain: where the cycles of the paper's balancing and precompositing variants go.
# For each size in SIZES (default "128 256") it renders the MR brain WtO frame (--fit stretch,
# threshold THRESHOLD, default 10, view VIEW, PES PEs, default 16384) four ways: no balancing,
# static balancing, dynamic balancing, static balancing with precompositing; simulates each on
# the calibrated machine (CFG, default sim/configs/mp2-16k-cal.cfg, or mp2-4k-cal.cfg for
# 4096 PEs) with a profile, and prints a table of the four frames and the `tinspect diff` of
# static against none, dynamic against static and precompositing against static (the top TOP
# lines, default 12).  Writes $OUT/explain.md (default out/explain); frames are cached there
# and redone when pwarp, mp2sim or the config is newer.  Needs `make data`.
set -u
BIN=${BIN:-bin}
OUT=${OUT:-out/explain}
SIZES=${SIZES:-128 256}
THRESHOLD=${THRESHOLD:-10}
VIEW=${VIEW:-30,20,0}
PES=${PES:-16384}
TOP=${TOP:-12}
case "$PES" in
    4096) CFG=${CFG:-sim/configs/mp2-4k-cal.cfg} ;;
    *) CFG=${CFG:-sim/configs/mp2-16k-cal.cfg} ;;
esac
for f in "$BIN/pwarp" "$BIN/mp2sim" "$BIN/tinspect" "$CFG"; do
    [ -e "$f" ] || { echo "explain: $f: not found (run make)" >&2; exit 2; }
done
mkdir -p "$OUT" || exit 1
. "$(dirname "$0")/progress.sh"

RUNS="none static dynamic precomp"
label() {
    case "$1" in none) echo "no balancing" ;; static) echo "static" ;; dynamic) echo "dynamic" ;;
                 precomp) echo "static + precompositing" ;; esac
}
opts() {
    case "$1" in none) echo "--lb none" ;; static) echo "--lb static" ;; dynamic) echo "--lb dynamic" ;;
                 precomp) echo "--lb static --precomposite" ;; esac
}
# frame RUN N: render and simulate once; $OUT/wto_N_RUN.{trace,sim.json,prof}
frame() {
    local p="$OUT/wto_$2_$1"
    if [ ! -f "$p.trace" ] || [ "$BIN/pwarp" -nt "$p.trace" ]; then
        rm -f "$p.sim.json" "$p.prof"
        # shellcheck disable=SC2046
        "$BIN/pwarp" --volume mrbrain --fit stretch --size "$2" --alg wto --threshold "$THRESHOLD" \
            --pes "$PES" --view "$VIEW" $(opts "$1") -o "$p" >"$p.log" 2>"$p.err" ||
            { echo "explain: pwarp failed for $(label "$1") at $2³: $(tail -1 "$p.err")" >&2; return 1; }
    fi
    if [ ! -f "$p.sim.json" ] || [ ! -f "$p.prof" ] || [ "$p.trace" -nt "$p.sim.json" ] ||
       [ "$CFG" -nt "$p.sim.json" ] || [ "$BIN/mp2sim" -nt "$p.sim.json" ]; then
        "$BIN/mp2sim" --machine "$CFG" "$p.trace" --quiet --stats "$p.sim.json" --profile "$p.prof" ||
            { echo "explain: simulation failed for $(label "$1") at $2³" >&2; return 1; }
    fi
}
num() { grep -o "\"$1\": [0-9.e+-]*" "$2" | head -1 | sed 's/.*: //'; }
# field REGION KEY FILE: a value of one region of the stats
field() { grep -o "{\"name\": \"$1\", .*" "$3" | head -1 | grep -o "\"$2\": [0-9.e+-]*" | head -1 | sed 's/.*: //'; }
# row RUN N: one line of the table
row() {
    local f="$OUT/wto_$2_$1.sim.json"
    awk -v l="$(label "$1")" -v c="$(num cycles "$f")" -v mhz="$(num clock_mhz "$f")" \
        -v pps="$(field pps cycles "$f")" -v w="$(field warp cycles "$f")" \
        -v b="$(field balance cycles "$f")" -v cs="$(field composite cycles "$f")" \
        -v r="$(num router_rounds "$f")" -v pi="$(num plural_instructions "$f")" \
        -v ppi="$(field pps plural_instructions "$f")" \
        -v wm="$(field warp masked_pe_cycles "$f")" -v e="$(field warp simd_efficiency "$f")" \
        'function ms(x) { return sprintf("%.1f", x / mhz / 1000) }
        BEGIN { printf "| %s | %s | %s | %s | %s | %d | %d | %.3f | %.3g |\n", l, ms(c - pps), ms(w),
                       b == "" ? "-" : ms(b), ms(cs), r, pi - ppi, e, wm }'
}

set -- $SIZES
progress_start explain $(($# * 4))
for n in $SIZES; do
    for r in $RUNS; do
        progress_step "WtO ${n}^3 $(label $r)"
        frame "$r" "$n" || exit 1
    done
done
progress_end

diffs() { # A B N: the diff of run B against run A
    "$BIN/tinspect" diff "$OUT/wto_$3_$1.prof" "$OUT/wto_$3_$2.prof" -n "$TOP"
}
tmp="$OUT/explain.md.tmp"
{
echo "# Where the cycles go: WtO, threshold $THRESHOLD, $PES PEs (MR brain, --fit stretch, view $VIEW)"
echo
echo "Machine: $(basename "$CFG" .cfg) ($(sed -n 3p "$CFG" | sed 's/^# //'))."
echo "A frame is the paper's (everything but the PPS); the balancing region is part of the warp."
echo "SIMD efficiency and masked PE-cycles are the warp region's."
for n in $SIZES; do
    echo
    echo "## ${n}³"
    echo
    echo "| run | frame ms | warp ms | balancing ms | composite ms | router rounds | plural instructions | SIMD efficiency | masked PE-cycles |"
    echo "|---|---|---|---|---|---|---|---|---|"
    for r in $RUNS; do row "$r" "$n"; done
    for pair in "none static" "static dynamic" "static precomp"; do
        set -- $pair
        echo
        echo "### ${n}³: $(label "$2") against $(label "$1")"
        echo
        echo '```'
        diffs "$1" "$2" "$n"
        echo '```'
    done
done
} >"$tmp" || { rm -f "$tmp"; exit 1; }
mv -f "$tmp" "$OUT/explain.md"
grep -E '^(#|\||B-A )' "$OUT/explain.md"
echo "explain: $OUT/explain.md"
