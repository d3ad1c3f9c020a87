#!/usr/bin/env bash
# Fits the calibrated MP-2 configs (sim/configs/mp2-16k-cal.cfg, mp2-4k-cal.cfg, and the
# MP-1 one, mp1-16k-cal.cfg) to the six numbers of tools/paper/table5-16k.tsv -- the paper's
# Table 5 16K row, the baseline wz and wt frames of the MR brain at 64^3, 128^3, 256^3 --
# and to nothing else (DESIGN.md section 3).  Every other table is then a prediction.
#
# The model adds two free parameters to the spec machine (a third is allowed and not used),
# each a physical quantity with a lower bound from the spec (nothing may be cheaper):
#   acu.issue     cycles between two plural instructions the ACU broadcasts to the array.  The
#                 ACU runs ahead of the array through the broadcast queue, so a plural
#                 instruction costs max(acu.issue, its class cost) in a stream of them: it is
#                 the machine's instruction rate for everything the peak rates do not cover
#                 (decode, operand addresses, the broadcast itself).  Bound 1 [E]: one per
#                 clock at the ACU's ~12 MIPS.
#   router.setup  cycles a router round costs on top of its data bits: opening the circuit
#                 through the three stages (steering bits), the acknowledgement, and the
#                 ACU's loop that starts the next round.  Paid per round, i.e. per message at
#                 the busiest port (a permutation at 16K takes >= 16 rounds), never per
#                 instruction.  Bound 8 [D] from 1.3 GB/s at 16K.
# Every op-class cost stays at its peak-rate value (68,000 MIPS, 6.3 GFLOPS [D]).
#
# The frame is the paper's: resampling plus compositing (every region but the PPS, which the
# paper's frame times leave out: Table 7 splits the frame into resampling and compositing
# only).  The PPS is reported on its own.
#
# Method: the six frames are generated once (cached in WORKDIR) and simulated at trial
# parameters; a few Gauss-Newton steps with finite differences minimise the rms relative
# error, parameters rounded to whole cycles and kept at or above their bounds.  The written
# configs are simulated once more on all six frames and the real errors printed.
# Usage: tools/calibrate.sh [WORKDIR]   (default out/cal; ISSUE0, SETUP0: the starting point,
# MAX_STEPS: at most this many steps, default 4; it stops early when a step changes nothing)
set -eu
BIN=${BIN:-bin}
W=${1:-out/cal}
TABLE=${TABLE:-tools/paper/table5-16k.tsv}
VIEW=${VIEW:-30,20,0}
FIT=${FIT:-stretch}
mkdir -p "$W"
spec=sim/configs/mp2-16k.cfg
fitopt=(--fit "$FIT")

# frame_cycles STATS -> cycles of the frame (all but the PPS region)
frame_cycles() {
    awk '{ if (match($0, /"cycles": [0-9]+/) && !tot) tot = substr($0, RSTART + 10, RLENGTH - 10) + 0
           if (match($0, /\{"name": "pps", "entries": [0-9]+, "cycles": [0-9]+/)) {
               s = substr($0, RSTART, RLENGTH); sub(/.*"cycles": /, "", s); pps = s + 0 } }
         END { print tot - pps }' "$1"
}

rows=()
while IFS=$'\t' read -r alg n t; do
    case "$alg" in wz|wt) ;; *) continue ;; esac
    p="$W/mr${n}_$alg"
    [ -f "$p.trace" ] && [ "$p.trace" -nt "$BIN/pwarp" ] ||
        "$BIN/pwarp" --volume mrbrain --size "$n" --alg "$alg" --pes 16384 --view "$VIEW" \
            ${fitopt[@]+"${fitopt[@]}"} -o "$p" >/dev/null
    [ "$p.spec.json" -nt "$p.trace" ] && [ "$p.spec.json" -nt $spec ] &&
        [ "$p.spec.json" -nt "$BIN/mp2sim" ] ||
        "$BIN/mp2sim" --machine $spec "$p.trace" --quiet --stats "$p.spec.json"
    rows+=("$alg$n $t $(frame_cycles "$p.spec.json")")
done < <(grep -v '^#' "$TABLE")
[ ${#rows[@]} -eq 6 ] || { echo "calibrate: $TABLE must hold the six 16K cells" >&2; exit 2; }
mhz=$(awk -F= '/^clock_mhz/ { print $2 + 0 }' $spec)
s_lo=$(awk -F= '/^router.setup/ { print $2 + 0 }' $spec)
i_lo=$(awk -F= '/^acu.issue/ { print $2 + 0 }' $spec)

# cfg_with ISSUE SETUP OUT: the spec 16K config with the two parameters set
cfg_with() {
    sed -e "s/^acu\.issue *=.*/acu.issue = $1/" -e "s/^router\.setup *=.*/router.setup = $2/" \
        $spec >"$3"
}
# frames ISSUE SETUP -> the six frame times in cycles, one line
frames() {
    local c="$W/try_$1_$2.cfg" out="" r
    cfg_with "$1" "$2" "$c"
    for r in "${rows[@]}"; do
        read -r nm _ <<<"$r"
        local p="$W/mr${nm:2}_${nm:0:2}"
        "$BIN/mp2sim" --machine "$c" "$p.trace" --quiet --stats "$W/try.json"
        out="$out $(frame_cycles "$W/try.json")"
    done
    rm -f "$c" "$W/try.json"
    echo $out
}
targets=$(for r in "${rows[@]}"; do read -r _ t _ <<<"$r"; echo "$t"; done | tr '\n' ' ')
# Gauss-Newton on the relative errors, finite differences, parameters kept at or above their
# bounds and rounded to whole cycles; a few steps suffice (the frame time is close to linear
# in both: issue-bound stretches of the program scale with acu.issue, router rounds with
# router.setup).
issue=${ISSUE0:-100}
setup=${SETUP0:-100}
for it in $(seq 1 "${MAX_STEPS:-4}"); do
    prev="$issue $setup"
    f0=$(frames $issue $setup)
    fi=$(frames $((issue + 8)) $setup)
    fs=$(frames $issue $((setup + 8)))
    read -r issue setup rms <<<"$(awk -v t="$targets" -v a="$f0" -v b="$fi" -v c="$fs" \
        -v i="$issue" -v s="$setup" -v mhz="$mhz" -v ilo="$i_lo" -v slo="$s_lo" 'BEGIN {
        n = split(t, T, " "); split(a, A, " "); split(b, B, " "); split(c, C, " ")
        for (k = 1; k <= n; k++) {
            tk = T[k] * mhz * 1000; r = 1 - A[k] / tk
            ji = (B[k] - A[k]) / 8 / tk; js = (C[k] - A[k]) / 8 / tk
            Sii += ji * ji; Sis += ji * js; Sss += js * js; Sir += ji * r; Ssr += js * r
            e += (A[k] / tk - 1) ^ 2
        }
        det = Sii * Sss - Sis * Sis
        di = (Sir * Sss - Ssr * Sis) / det; ds = (Sii * Ssr - Sis * Sir) / det
        ni = i + di; ns = s + ds
        if (ni < ilo) { ni = ilo; ns = s + Ssr / Sss }      # a bound is active: refit the other
        if (ns < slo) { ns = slo; ni = i + Sir / Sii; if (ni < ilo) ni = ilo }
        printf "%d %d %.4f\n", int(ni + 0.5), int(ns + 0.5), sqrt(e / n) }')"
    echo "  step $it: rms relative error before the step $(awk -v r="$rms" 'BEGIN { printf "%.1f%%", 100 * r }'); next acu.issue $issue, router.setup $setup"
    [ "$prev" = "$issue $setup" ] && break
done
echo "parameters: acu.issue = $issue cycles per plural instruction (bound $i_lo), router.setup = $setup cycles per round (bound $s_lo)"

# write_cal SPEC OUT NAME: the spec file with the three parameters applied
write_cal() {
    awk -v is="$issue" -v st="$setup" -v nm="$3" -v tab="$TABLE" '
        NR == 1 { print "# " nm ".cfg -- the spec machine with the two calibrated parameters of"
                  print "# tools/calibrate.sh, fitted to " tab " (the paper'"'"'s Table 5 16K row) only:"
                  print "# acu.issue " is " cycles per plural instruction, router.setup " st " cycles per round."
                  print "# Generated; do not edit by hand.  Every other key is the spec value."; next }
        /^name *=/ { print "name = " nm; next }
        /^acu\.issue *=/ { printf "%-26s # [E] calibrated: cycles between two plural instructions the ACU broadcasts (bound 1: one per clock)\n", "acu.issue = " is; next }
        /^router\.setup *=/ { printf "%-26s # [E] calibrated: cycles per router round on top of the data bits (bound 8 [D] from 1.3 GB/s)\n", "router.setup = " st; next }
        { print }' "$1" >"$2.tmp"
    mv "$2.tmp" "$2"
}
write_cal $spec sim/configs/mp2-16k-cal.cfg mp2-16k-cal
write_cal sim/configs/mp2-4k.cfg sim/configs/mp2-4k-cal.cfg mp2-4k-cal
# The MP-1 router has the same published rate (1.28 GB/s at 16K [Q, netlib]), so its
# round cost carries over; the ACU issue interval is carried over as an assumption (its ACU
# differs) that the MP-1 figures in make paper then test.
write_cal sim/configs/mp1-16k.cfg sim/configs/mp1-16k-cal.cfg mp1-16k-cal
# The machines larger than the MP-2 at its speeds (tools/whatif.sh): the same two parameters
# (per instruction and per router round, neither depends on the PE count).
write_cal sim/configs/mp2-64k.cfg sim/configs/mp2-64k-cal.cfg mp2-64k-cal
write_cal sim/configs/mp2-1m.cfg sim/configs/mp2-1m-cal.cfg mp2-1m-cal
echo "wrote sim/configs/mp2-16k-cal.cfg, mp2-4k-cal.cfg, mp1-16k-cal.cfg, mp2-64k-cal.cfg, mp2-1m-cal.cfg"

echo "check (the six frames simulated on mp2-16k-cal.cfg):"
for r in "${rows[@]}"; do
    read -r nm t _ <<<"$r"
    alg=${nm:0:2}; n=${nm:2}
    p="$W/mr${n}_$alg"
    "$BIN/mp2sim" --machine sim/configs/mp2-16k-cal.cfg "$p.trace" --quiet --stats "$p.cal.json"
    c=$(frame_cycles "$p.cal.json")
    awk -v nm="$nm" -v t="$t" -v c="$c" -v mhz="$mhz" 'BEGIN {
        ms = c / mhz / 1000; printf "  %-6s paper %7.1f ms  calibrated %8.1f ms  (%+.1f%%)\n", nm, t, ms, 100 * (ms / t - 1) }'
done
