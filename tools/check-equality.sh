#!/usr/bin/env bash
# check-equality.sh — the full equality grid (not run by make test): for every variant of
# pwarp's trace generation, the simulated image against `pwarp`'s native image (max
# difference ≤ 1 grey level) and zero router collisions, on the head phantom at 64³ and, if
# data/ holds it (`make data`), the MR brain at 64³ and 128³, over 1K, 4K and 16K PEs.
# Prints one table row per run and a closing count; exit status 1 if any run fails.
#   tools/check-equality.sh [OUTDIR]        (default: a temporary folder, removed after)
#   QUICK=1 tools/check-equality.sh         only 1K and 4K PEs
# Progress (the cell, how many remain, the time left) goes to stderr on a terminal, or with
# PROGRESS=1 (tools/progress.sh).
set -u
BIN=${BIN:-bin}
VIEW=${VIEW:-30,20,10}
out=${1:-}
if [ -z "$out" ]; then
    out=$(mktemp -d)
    trap 'rm -rf "$out"' EXIT
fi
mkdir -p "$out"

volumes=("phantom:head 64")
if [ -f data/brain.256x256x109 ]; then
    volumes+=("mrbrain 64" "mrbrain 128")
fi
pes_list=(1024 4096 16384)
[ "${QUICK:-0}" = 1 ] && pes_list=(1024 4096)

# alg threshold lb precomposite
variants=(
    "wz 0 none 0" "wt 0 none 0" "wz 0 none 1" "wt 0 none 1"
    "wzo 0 none 0" "wto 0 none 0" "wzo 10 none 0" "wto 10 none 0" "wto -1 none 0"
    "wzo 10 static 0" "wto 10 static 0" "wto 50 static 0"
    "wzo 10 dynamic 0" "wto 10 dynamic 0"
    "wto 10 none 1" "wto 10 static 1" "wzo 10 dynamic 1"
)

# progress on stderr (tools/progress.sh): the cell, how many remain, the time left
. "$(dirname "$0")/progress.sh"
progress_start check-equality $((${#volumes[@]} * ${#pes_list[@]} * ${#variants[@]}))

printf '%-14s %4s %6s %-4s %4s %-8s %3s | %5s %10s %10s %8s  %s\n' volume n pes alg thr lb pc \
    maxd collisions sim_ms simd_eff result
pass=0
fail=0
nofit=0
for vs in "${volumes[@]}"; do
    read -r vol n <<<"$vs"
    for pes in "${pes_list[@]}"; do
        for v in "${variants[@]}"; do
            read -r alg thr lb pc <<<"$v"
            tag="${vol//[:\/]/_}_${n}_${pes}_${alg}_${thr}_${lb}_${pc}"
            progress_step "$vol ${n}^3, $pes PEs, $alg threshold $thr, lb $lb, precomposite $pc"
            pre="$out/$tag"
            extra=()
            [ "$pc" = 1 ] && extra=(--precomposite)
            maxd=- coll=- ms=- eff=- res=ok
            if ! "$BIN/pwarp" --volume "$vol" --size "$n" --pes "$pes" --alg "$alg" \
                --threshold "$thr" --lb "$lb" --view "$VIEW" "${extra[@]}" -o "$pre" \
                >"$pre.gen.log" 2>&1; then
                # pwarp's error is its first line beginning "pwarp:"; a frame whose data do
                # not fit the machine's PE memory is a limit of the machine, not a failure
                err=$(grep -m1 '^pwarp: ' "$pre.gen.log" || tail -1 "$pre.gen.log")
                if grep -q 'bytes of PE memory per PE but the machine has' <<<"$err"; then
                    res="does not fit: ${err#pwarp: }"
                else
                    res="GENERATION FAILED: $err"
                fi
            elif ! "$BIN/mp2sim" "$pre.trace" --image "$pre.sim.png" >"$pre.sim.log" 2>&1; then
                res="SIMULATION FAILED: $(tail -1 "$pre.sim.log")"
            else
                d=$("$BIN/tinspect" imgdiff "$pre.sim.png" "$pre.native.png" 2>&1)
                drc=$?
                maxd=$(sed -n 's/.*max |a-b| = \([0-9]*\).*/\1/p' <<<"$d")
                coll=$(sed -n 's/.* \([0-9]*\) collisions.*/\1/p' "$pre.sim.log")
                ms=$(sed -n 's/^  cycles *[0-9]* (\([0-9.]*\) ms).*/\1/p' "$pre.sim.log")
                eff=$(awk '/SIMD efficiency/ {print $3}' "$pre.sim.log")
                [ "$drc" -ne 0 ] && res="IMAGE DIFFERS"
                [ "${coll:-1}" != 0 ] && res="ROUTER COLLISIONS"
            fi
            printf '%-14s %4s %6s %-4s %4s %-8s %3s | %5s %10s %10s %8s  %s\n' "$vol" "$n" \
                "$pes" "$alg" "$thr" "$lb" "$pc" "$maxd" "$coll" "$ms" "$eff" "$res"
            case $res in
            ok) pass=$((pass + 1)) ;;
            "does not fit"*) nofit=$((nofit + 1)) ;;
            *) fail=$((fail + 1)) ;;
            esac
            rm -f "$pre.pmem" "$pre.balance.pmem"
        done
    done
done
progress_end
echo "equality: $pass passed, $fail failed, $nofit do not fit the machine"
[ "$fail" -eq 0 ]
