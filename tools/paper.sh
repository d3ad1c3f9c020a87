#!/usr/bin/env bash
# make paper: every cell of the paper's Tables 1-7 as paper / predicted / signed error, for
# the MR brain (needs `make data`), then a view sweep, the MP-1 against its published
# figures, and the figures under $OUT.  Every frame is rendered by pwarp (the paper's way:
# --fit stretch when pwarp has it) and simulated on the calibrated machines (mp2-*-cal.cfg,
# fitted by tools/calibrate.sh to Table 5's 16K row only: the six cells marked * below).
# Every other cell is a prediction; the last lines give the rms error of the held-out cells
# of each table.  A frame's time is the paper's: resampling plus compositing (every region
# but the PPS); the PPS is reported on its own.
# Frames are cached in $OUT (default out/paper; a frame is redone when pwarp, mp2sim or the
# config is newer); SIZES (default "64 128 256"), THRESHOLDS (default "0 1 5 10 50"),
# SWEEP_SIZE (default 64; "none" skips the sweep) restrict the work; CFG_DIR (default
# sim/configs) holds the calibrated configs; FRAME_PPS=1 counts the PPS in the frame (how the
# earlier one-factor calibration was fitted).  Writes $OUT/tables.md.
set -u
BIN=${BIN:-bin}
OUT=${OUT:-out/paper}
SIZES=${SIZES:-64 128 256}
THRESHOLDS=${THRESHOLDS:-0 1 5 10 50}
VIEW=${VIEW:-30,20,0}
SWEEP_SIZE=${SWEEP_SIZE:-64}
mkdir -p "$OUT"
fitopt=(--fit stretch)
# progress on stderr (tools/progress.sh): the frame, how many remain, the time left
. "$(dirname "$0")/progress.sh"
# frames outside the counted loop say what they render (stderr)
progress_note() { [ "${_pg_counted:-0}" = 1 ] || printf '%s\n' "$*" >&2; }

num() { grep -o "\"$1\": [0-9.e+-]*" "$2" | head -1 | sed 's/.*: //'; }
region() { grep -o "{\"name\": \"$1\", \"entries\": [0-9]*, \"cycles\": [0-9]*" "$2" | head -1 | sed 's/.*"cycles": //'; }
CFG_DIR=${CFG_DIR:-sim/configs}
cfg_of() { # PES|mp1 -> calibrated config
    case "$1" in 4096) echo $CFG_DIR/mp2-4k-cal.cfg ;; mp1) echo $CFG_DIR/mp1-16k-cal.cfg ;;
                 *) echo $CFG_DIR/mp2-16k-cal.cfg ;; esac
}
# frame NAME PES|mp1 ARGS...: render and simulate once; results in $OUT/NAME.{json,sim.json}
frame() {
    local name=$1 m=$2
    shift 2
    local p="$OUT/$name" pes=$m cfg
    [ "$m" = mp1 ] && pes=16384
    cfg=$(cfg_of "$m")
    if [ ! -f "$p.trace" ] || [ "$BIN/pwarp" -nt "$p.trace" ]; then
        [ -f "$p.fail" ] && [ ! "$BIN/pwarp" -nt "$p.fail" ] && return
        rm -f "$p.fail" "$p.sim.json"
        progress_note "paper: rendering $name"
        "$BIN/pwarp" --volume mrbrain --pes "$pes" --view "$VIEW" ${fitopt[@]+"${fitopt[@]}"} "$@" \
            -o "$p" >"$p.log" 2>"$p.err" ||
            { tail -1 "$p.err" | sed 's/^pwarp: //' >"$p.fail"; return; }
    fi
    if [ ! -f "$p.sim.json" ] || [ "$p.trace" -nt "$p.sim.json" ] || [ "$cfg" -nt "$p.sim.json" ] ||
       [ "$BIN/mp2sim" -nt "$p.sim.json" ]; then
        "$BIN/mp2sim" --machine "$cfg" "$p.trace" --quiet --stats "$p.sim.json" ||
            echo "simulation failed" >"$p.fail"
    fi
}
fails() { [ -f "$OUT/$1.fail" ]; }
# ms NAME -> the frame (all but the PPS) in ms, or "-"
ms() {
    local f="$OUT/$1.sim.json"
    if fails "$1" || [ ! -f "$f" ]; then echo "-"; return; fi
    awk -v c="$(num cycles "$f")" -v p="$(region pps "$f")" -v mhz="$(num clock_mhz "$f")" \
        -v k="${FRAME_PPS:-0}" 'BEGIN { if (k == 1) p = 0; printf "%.1f", (c - p) / mhz / 1000 }'
}
pps_ms() { local f="$OUT/$1.sim.json"; [ -f "$f" ] && awk -v p="$(region pps "$f")" -v mhz="$(num clock_mhz "$f")" 'BEGIN { printf "%.1f", p / mhz / 1000 }' || echo "-"; }
why() { sed -E 's/.*needs ([0-9]+) bytes of PE memory per PE but the machine has ([0-9]+).*/does not fit: needs \1 of \2 bytes per PE/' "$OUT/$1.fail" | cut -c1-60; }
rms() { grep -o '"rms_vs_baseline": [0-9.]*' "$OUT/$1.json" 2>/dev/null | sed 's/.*: //'; }
# Errors of the held-out cells, one file per table: rel (relative, %) or abs (points, units)
ERR="$OUT/.errors"
: >"$ERR"
: >"$OUT/fig_speedup.tsv"
# cell TABLE KIND PAPER PRED [fit]: prints "paper / pred / err" and records a held-out error
cell() {
    awk -v tb="$1" -v k="$2" -v a="$3" -v b="$4" -v fit="${5:-}" -v err="$ERR" 'BEGIN {
        if (b == "-" || b == "" || a == "-" || a == "") { printf "%s / %s", a, (b == "" ? "-" : b); exit }
        if (k == "rel") { e = 100 * (b / a - 1); s = sprintf("%+.0f%%", e) }
        else if (k == "pts") { e = b - a; s = sprintf("%+.1f pts", e) }
        else { e = b - a; s = sprintf("%+.2f", e) }
        printf "%s%s / %s / %s", a, fit, b, s
        if (fit == "") print tb, k, e >> err }'
}

declare -A P5=([zoh64_16]=24 [zoh128_16]=153 [zoh256_16]=1182 [tril64_16]=41 [tril128_16]=288 [tril256_16]=2243
               [zoh64_4]=83 [zoh128_4]=621 [zoh256_4]=4874 [tril64_4]=145 [tril128_4]=1107 [tril256_4]=8738)
declare -A P3 P4
set_t() { local -n arr=$1; local k=$2; shift 2; for t in 0 1 5 10 50; do arr[${k}_$t]=$1; shift; done; }
set_t P3 zoh64_16 44 44 21 20 14; set_t P3 zoh128_16 301 294 126 116 73; set_t P3 zoh256_16 1686 1582 742 658 427
set_t P3 tril64_16 49 48 22 22 14; set_t P3 tril128_16 335 327 137 126 78; set_t P3 tril256_16 1867 1751 804 710 456
set_t P3 zoh64_4 145 139 66 61 40; set_t P3 zoh128_4 1090 1055 461 421 261
set_t P3 tril64_4 161 154 71 66 42; set_t P3 tril128_4 1214 1175 504 459 282
set_t P4 zoh64 3.30 3.20 3.17 2.98 2.90; set_t P4 zoh128 3.62 3.59 3.66 3.62 3.58
set_t P4 tril64 3.32 3.21 3.22 3.01 2.95; set_t P4 tril128 3.63 3.60 3.68 3.65 3.60
declare -A P6=([zoh64]=3.54 [zoh128]=4.05 [zoh256]=4.12 [tril64]=3.56 [tril128]=3.85 [tril256]=3.90)
declare -A P2=([0]=83 [1]=78 [5]=36 [10]=32 [50]=20)
declare -A PR=([0]=0.868 [1]=0.922 [5]=2.741 [10]=2.968 [50]=7.218)
declare -A P7=([64_0]=9.6 [64_50]=32.3 [128_0]=4 [128_50]=17.1 [256_0]=3.7 [256_50]=15)
div() { awk -v a="$1" -v b="$2" 'BEGIN { if (a == "-" || b == "-" || b == 0) print "-"; else printf "%.2f", a / b }'; }
k_of() { [ "$1" = 4096 ] && echo 4 || echo 16; }
big=$(for n in $SIZES; do echo $n; done | tail -1)
# render everything first (progress goes to stderr), then print
nsz=$(set -- $SIZES; echo $#) nthr=$(set -- $THRESHOLDS; echo $#)
progress_start paper $((2 * nsz * (2 + 2 * nthr)))
_pg_counted=1
for pes in 16384 4096; do k=$(k_of $pes)
    for n in $SIZES; do
        for alg in wz wt; do
            progress_step "$alg ${n}^3 on $pes PEs"
            frame base_${alg}_${n}_$k $pes --alg $alg --size $n
        done
        for alg in wzo wto; do for t in $THRESHOLDS; do
            progress_step "$alg ${n}^3 on $pes PEs, T=$t, static"
            frame oct_${alg}_${n}_${k}_t$t $pes --alg $alg --size $n --threshold $t --lb static
        done; done
    done
done
progress_end
_pg_counted=0

{
echo "# The paper's tables, simulated (MR brain, view $VIEW${fitopt[@]+, ${fitopt[*]}})"
echo
echo "Each cell: paper / predicted / signed error.  Predicted = the calibrated model"
echo "($(sed -n 3p $CFG_DIR/mp2-16k-cal.cfg | sed 's/^# //')),"
echo "fitted to the six cells marked * (Table 5, 16K); every other cell is held out."
echo "Times are the paper's frame: resampling + compositing, the PPS apart."
echo
echo "## Table 5: baseline (Wz, Wt), ms"
echo
echo "| PEs | interp | $(for n in $SIZES; do printf '%s³ | ' $n; done)PPS (not in the frame) |"
echo "|---|---|$(for n in $SIZES; do printf -- '---|'; done)---|"
for pes in 16384 4096; do k=$(k_of $pes)
    for i in zoh tril; do
        alg=wz; [ $i = tril ] && alg=wt
        fit=""; [ $k = 16 ] && fit="*"
        row="| $pes | $i |"
        for n in $SIZES; do row="$row $(cell 5 rel "${P5[${i}${n}_$k]}" "$(ms base_${alg}_${n}_$k)" "$fit") |"; done
        echo "$row $(pps_ms base_${alg}_${big}_$k) ms |"
    done
done
echo
echo "## Table 6: baseline speedup 4K / 16K"
echo
echo "| interp | $(for n in $SIZES; do printf '%s³ | ' $n; done)"
echo "|---|$(for n in $SIZES; do printf -- '---|'; done)"
for i in zoh tril; do
    alg=wz; [ $i = tril ] && alg=wt
    row="| $i |"
    for n in $SIZES; do
        sp=$(div "$(ms base_${alg}_${n}_4)" "$(ms base_${alg}_${n}_16)")
        row="$row $(cell 6 abs "${P6[${i}$n]}" "$sp") |"
        printf '%s\t%s\t%s\n' "$alg ${n}³" "${P6[${i}$n]}" "$sp" >>"$OUT/fig_speedup.tsv"
    done
    echo "$row"
done
echo
echo "## Table 3: octree variants (WzO, WtO), static load balancing, ms"
echo
for pes in 16384 4096; do k=$(k_of $pes)
    echo "### $pes PEs"
    echo
    echo "| size | interp | $(for t in $THRESHOLDS; do printf 'T=%s | ' $t; done)"
    echo "|---|---|$(for t in $THRESHOLDS; do printf -- '---|'; done)"
    for n in $SIZES; do
        for i in zoh tril; do
            alg=wzo; [ $i = tril ] && alg=wto
            row="| ${n}³ | $i |"
            for t in $THRESHOLDS; do
                nm=oct_${alg}_${n}_${k}_t$t; pv=${P3[${i}${n}_${k}_$t]:--}
                if fails $nm; then row="$row $pv / $(why $nm) |"
                else row="$row $(cell 3 rel "$pv" "$(ms $nm)") |"; fi
            done
            echo "$row"
        done
    done
    echo
done
echo "## Table 4: octree speedup 4K / 16K"
echo
echo "| size | interp | $(for t in $THRESHOLDS; do printf 'T=%s | ' $t; done)"
echo "|---|---|$(for t in $THRESHOLDS; do printf -- '---|'; done)"
for n in $SIZES; do
    [ $n = 256 ] && continue
    for i in zoh tril; do
        alg=wzo; [ $i = tril ] && alg=wto
        row="| ${n}³ | $i |"
        for t in $THRESHOLDS; do
            sp=$(div "$(ms oct_${alg}_${n}_4_t$t)" "$(ms oct_${alg}_${n}_16_t$t)")
            row="$row $(cell 4 abs "${P4[${i}${n}_$t]:--}" "$sp") |"
            printf '%s\t%s\t%s\n' "$alg ${n}³ T=$t" "${P4[${i}${n}_$t]:--}" "$sp" >>"$OUT/fig_speedup.tsv"
        done
        echo "$row"
    done
done
echo
echo "## Table 2: quality and time, WtO ${big}³ on 16K (the paper: 256³)"
echo
echo "| threshold | $(for t in $THRESHOLDS; do printf '%s | ' $t; done)"
echo "|---|$(for t in $THRESHOLDS; do printf -- '---|'; done)"
row="| RMS error vs Wt |"
for t in $THRESHOLDS; do row="$row $(cell 2rms abs "${PR[$t]}" "$(rms oct_wto_${big}_16_t$t)") |"; done; echo "$row"
row="| run time, ms |"
for t in $THRESHOLDS; do
    pv=-; [ $big = 256 ] && pv=${P3[tril256_16_$t]}
    row="$row $(cell 2ms rel "$pv" "$(ms oct_wto_${big}_16_t$t)") |"
done; echo "$row"
row="| % of baseline |"
for t in $THRESHOLDS; do
    pc=$(awk -v a="$(ms oct_wto_${big}_16_t$t)" -v b="$(ms base_wt_${big}_16)" 'BEGIN { if (a == "-" || b == "-") print "-"; else printf "%.0f", 100 * a / b }')
    row="$row $(cell 2 pts "${P2[$t]}" "$pc") |"
done; echo "$row"
echo
echo "## Table 7: compositing share of the frame, WtO on 16K, %"
echo
echo "| size | T=0 | T=50 | compositing ms, T=0 / T=50 (paper ≈ 4.6, 13.3, 69 at 64³, 128³, 256³) |"
echo "|---|---|---|---|"
for n in $SIZES; do
    row="| ${n}³ |"; cms=""
    for t in 0 50; do
        f="$OUT/oct_wto_${n}_16_t$t.sim.json"
        if [ -f "$f" ] && ! fails oct_wto_${n}_16_t$t; then
            c=$(region composite "$f"); mhz=$(num clock_mhz "$f")
            sh=$(awk -v c="$c" -v t="$(num cycles "$f")" -v p="$(region pps "$f")" 'BEGIN { printf "%.1f", 100 * c / (t - p) }')
            cms="$cms$(awk -v c="$c" -v mhz="$mhz" 'BEGIN { printf "%.1f", c / mhz / 1000 }') "
        else sh=-; fi
        row="$row $(cell 7 pts "${P7[${n}_$t]}" "$sh") |"
    done
    echo "$row ${cms% } |"
done
echo
echo "## Table 1: Mvoxels/s (N³ / frame time)"
echo
echo "Octree variants at threshold 50; the 4K octree at 128³, everything else at 256³ (as the"
echo "paper; sizes not run are left out)."
echo
echo "| PEs | WzO | WtO | Wz | Wt |"
echo "|---|---|---|---|---|"
declare -A P1=([wzo_4]=8.04 [wto_4]=7.45 [wz_4]=3.44 [wt_4]=1.92 [wzo_16]=39.25 [wto_16]=36.81 [wz_16]=14.20 [wt_16]=7.48)
: >"$OUT/fig3.tsv"
for pes in 4096 16384; do k=$(k_of $pes)
    on=256; [ $pes = 4096 ] && on=128
    row="| $pes |"
    for a in wzo wto wz wt; do
        n=256; case $a in wzo|wto) n=$on; nm=oct_${a}_${n}_${k}_t50 ;; *) nm=base_${a}_${n}_$k ;; esac
        mv=$(awk -v m="$(ms $nm)" -v n=$n 'BEGIN { if (m == "-") print "-"; else printf "%.2f", n * n * n / m / 1000 }')
        case " $SIZES " in *" $n "*) ;; *) mv=- ;; esac
        row="$row $(cell 1 rel "${P1[${a}_$k]}" "$mv") |"
        printf '%s\t%s\t%s\t%s\n' "$pes" "$a" "${P1[${a}_$k]}" "$mv" >>"$OUT/fig3.tsv"
    done
    echo "$row"
done
echo
echo "## Static balancing iterations (paper: 10,000-16,000 on 16K, 2,800-3,600 on 4K)"
echo
echo "Each cell: the X-net program's iterations (dimension exchange + path, what the balance"
echo "trace runs) / iterations of the scheme Sect. 3 describes (pair a most and a least loaded"
echo "PE, move half their difference, until max - min <= 1), from the same loads."
echo
echo "| PEs | size | $(for t in $THRESHOLDS; do printf 'T=%s | ' $t; done)"
echo "|---|---|$(for t in $THRESHOLDS; do printf -- '---|'; done)"
for pes in 16384 4096; do k=$(k_of $pes)
    for n in $SIZES; do
        row="| $pes | ${n}³ |"
        for t in $THRESHOLDS; do
            it=$(grep -o '"iterations": [0-9]*' "$OUT/oct_wto_${n}_${k}_t$t.json" 2>/dev/null | head -1 | sed 's/.*: //')
            mm=$(grep -o '"iterations_maxmin": [0-9]*' "$OUT/oct_wto_${n}_${k}_t$t.json" 2>/dev/null | head -1 | sed 's/.*: //')
            row="$row ${it:--} / ${mm:--} |"
        done
        echo "$row"
    done
done
echo
if [ "$SWEEP_SIZE" != none ]; then
    echo "## View sweep: WtO ${SWEEP_SIZE}³, T=10, static, 16K (the paper's Fig. 9: constant over view angle)"
    echo
    echo "| axis | $(for a in 0 15 30 45 60 75 90; do printf '%s° | ' $a; done)spread |"
    echo "|---|$(for a in 0 15 30 45 60 75 90; do printf -- '---|'; done)---|"
    : >"$OUT/fig9.tsv"
    for ax in x y z xyz; do
        row="| $ax |"; vals=""
        for a in 0 15 30 45 60 75 90; do
            case $ax in x) v=$a,0,0 ;; y) v=0,$a,0 ;; z) v=0,0,$a ;; xyz) v=$a,$a,$a ;; esac
            VIEW=$v frame sweep_${ax}_$a 16384 --alg wto --size $SWEEP_SIZE --threshold 10 --lb static
            m=$(ms sweep_${ax}_$a); row="$row $m |"; vals="$vals $m"
            printf '%s\t%s\t%s\n' "$ax" "$a" "$m" >>"$OUT/fig9.tsv"
        done
        echo "$row $(awk -v v="$vals" 'BEGIN { n = split(v, x, " "); lo = hi = x[1]; s = 0
            for (i = 1; i <= n; i++) { if (x[i] < lo) lo = x[i]; if (x[i] > hi) hi = x[i]; s += x[i] }
            printf "%+.1f%% / %+.1f%% of the mean", 100 * (lo / (s / n) - 1), 100 * (hi / (s / n) - 1) }') |"
    done
    echo
fi
echo "## MP-1 (mp1-16k-cal.cfg: the same calibrated parameters on the MP-1's spec costs), 128³, 16K"
echo
frame mp1_wt_128 mp1 --alg wt --size 128 --pmem 16384
frame mp1_wz_128 mp1 --alg wz --size 128 --pmem 16384
echo "| frame | published | predicted |"
echo "|---|---|---|"
for a in wt wz; do
    if fails mp1_${a}_128; then echo "| $a | - | $(why mp1_${a}_128) |"; continue; fi
    m=$(ms mp1_${a}_128)
    case $a in
        wt) echo "| Wt 128³ | 2 frames/s ≈ 500 ms (Wittenbrink & Somani) | $m ms, $(awk -v m="$m" 'BEGIN { printf "%.1f frames/s", 1000 / m }') |" ;;
        wz) echo "| Wz 128³ | over 10 Mvoxels/s (the paper's Fig. 1) | $m ms, $(awk -v m="$m" 'BEGIN { printf "%.1f Mvoxels/s", 128 ^ 3 / m / 1000 }') |" ;;
    esac
done
echo
echo "## rms error of the held-out cells"
echo
# the targets of the held-out cells (Table 3: each cell within +-25 %, Table 4 +-0.2, ...)
awk 'BEGIN { tol["5"] = 10; tol["6"] = 0.2; tol["3"] = 25; tol["4"] = 0.2; tol["2"] = 10; tol["7"] = 3 }
     { k = $1; n[k]++; s[k] += $3 * $3; kind[k] = $2
       if ((k in tol) && ($3 < 0 ? -$3 : $3) <= tol[k] + 1e-9) in_t[k]++ }
     END { split("5 6 3 4 2 2ms 2rms 7 1", order, " ")
           name["5"] = "Table 5 (other cells), relative"; name["6"] = "Table 6 speedups, absolute"
           name["3"] = "Table 3, relative"; name["4"] = "Table 4 speedups, absolute"
           name["2"] = "Table 2 % of baseline, points"; name["2ms"] = "Table 2 run time, relative"
           name["2rms"] = "Table 2 RMS error, absolute"; name["7"] = "Table 7 compositing share, points"
           name["1"] = "Table 1 Mvoxels/s, relative"
           for (i = 1; i <= 9; i++) { k = order[i]; if (!(k in n)) continue
               r = sqrt(s[k] / n[k]); u = kind[k] == "rel" ? "%" : kind[k] == "pts" ? " pts" : ""
               w = ""
               if (k in tol) w = sprintf("; %d within the target, +-%g%s", in_t[k], tol[k], u)
               printf "- %s: rms %.2f%s over %d cells%s\n", name[k], r, u, n[k], w } }' "$ERR"
} | tee "$OUT/tables.md"
bash tools/paper-figs.sh "$OUT"
