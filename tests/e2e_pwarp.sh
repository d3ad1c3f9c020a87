#!/usr/bin/env bash
# e2e_pwarp.sh — end-to-end checks of bin/pwarp: outputs written, deterministic PNG and JSON
# (the "host" section aside), user errors exit 2 with one line naming the problem.
set -u
PWARP="${BIN:-bin}/pwarp"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
fails=0
ok() { echo "ok   $1"; }
bad() { echo "FAIL $1"; fails=$((fails + 1)); }

# 1. a native octree render with static balancing writes image, JSON and heatmaps
if "$PWARP" --native --volume phantom:box64 --alg wzo --lb static --pes 4096 --view 30,20,10 \
        -o "$tmp/a" >"$tmp/a.out" 2>&1 &&
   [ -s "$tmp/a.native.png" ] && [ -s "$tmp/a.json" ] && [ -s "$tmp/a.lb_before.png" ] &&
   [ -s "$tmp/a.lb_after.png" ]; then ok "wzo static writes its outputs"
else bad "wzo static writes its outputs"; cat "$tmp/a.out"; fi
grep -q '"iterations"' "$tmp/a.json" && grep -q '"rms_vs_baseline"' "$tmp/a.json" &&
    grep -q '"ghost"' "$tmp/a.json" && ok "JSON has balance, rms and ghost" ||
    bad "JSON has balance, rms and ghost"

# 2. deterministic: same run, byte-identical PNG, JSON identical outside "host"
"$PWARP" --native --volume phantom:box64 --alg wzo --lb static --pes 4096 --view 30,20,10 \
    -o "$tmp/b" >/dev/null 2>&1
cmp -s "$tmp/a.native.png" "$tmp/b.native.png" && ok "PNG deterministic" || bad "PNG deterministic"
if diff <(grep -v '"host"' "$tmp/a.json" | sed 's|/a\.|/X.|') \
        <(grep -v '"host"' "$tmp/b.json" | sed 's|/b\.|/X.|') >/dev/null; then
    ok "JSON deterministic"; else bad "JSON deterministic"; fi

# 3. every variant and option runs
for alg in wz wt wzo wto; do
    if "$PWARP" --native --volume phantom:head --size 32 --alg $alg --pes 1024 --threshold 5 \
            --lb dynamic --precomposite --view -20,45,5 -o "$tmp/v$alg" >/dev/null 2>&1 &&
       [ -s "$tmp/v$alg.native.png" ]; then ok "alg $alg"; else bad "alg $alg"; fi
done

# 3b. a raw volume with spacing: the JSON records fit, spacing and extent, the trace's .meta too
head -c 4096 /dev/zero | tr '\0' '\144' >"$tmp/s.raw"
if "$PWARP" --volume "raw:$tmp/s.raw:16x16x16:u8:1x1x0.5" --fit aspect --alg wz --pes 1024 \
        -o "$tmp/s" >/dev/null 2>&1 &&
   grep -q '"spacing": \[1, 1, 0.5\]' "$tmp/s.json" && grep -q '"fit": "aspect"' "$tmp/s.json" &&
   grep -q '"extent": \[16, 16, 8\]' "$tmp/s.json" && grep -q '^.meta fit=aspect' "$tmp/s.trace" &&
   grep -q '^.meta spacing=1,1,0.5' "$tmp/s.trace"; then ok "fit and spacing recorded"
else bad "fit and spacing recorded"; fi

# 4. user errors: exit 2, one line on stderr, naming the problem
expect_err() {
    local what="$1"; shift
    "$PWARP" "$@" >/dev/null 2>"$tmp/err"
    local rc=$?
    if [ $rc -eq 2 ] && [ "$(wc -l <"$tmp/err")" -eq 1 ] && grep -q -- "$what" "$tmp/err"; then
        ok "error: $what"
    else bad "error: $what (rc $rc: $(cat "$tmp/err"))"; fi
}
printf 'abc' >"$tmp/short.raw"
expect_err "short.raw: truncated" --native --volume "raw:$tmp/short.raw:4x4x4"
expect_err "unknown volume" --native --volume nosuch
MP2_DATA="$tmp/none" \
    expect_err "make data" --native --volume engine
expect_err "--fit squash: expected stretch, aspect or pad" --native --fit squash
printf 'abcdefgh' >"$tmp/c.raw"
expect_err "bad spacing '1x0x1'" --native --volume "raw:$tmp/c.raw:2x2x2:u8:1x0x1"
printf 'not a nifti header' >"$tmp/h.nii"
expect_err "h.nii: truncated NIfTI header" --native --volume "nifti:$tmp/h.nii"
expect_err "--alg" --native --alg wq
expect_err "--pes" --native --pes 2000
expect_err "--size" --native --size 100
# machines beyond the MP-2: square grids of 32x32 to 1024x1024 PEs, one clear line beyond
expect_err "--pes 2048: must be 1024, 4096, 16384, 65536, 262144 or 1048576 (a square grid" \
    --native --pes 2048
expect_err "--pes 2097152: expected an integer 1..1048576" --native --pes 2097152
expect_err "a 64³ cube is too small for 1048576 PEs (128 blocks along x)" --native --size 64 \
    --pes 1048576
expect_err "--size 1024: expected an integer 16..512" --native --size 1024
expect_err "--view" --native --view 1,2
expect_err "--tf" --native --tf 5,1,0.3
expect_err "trace generation needs -o PREFIX" --volume phantom:head
"$PWARP" --help | grep -q -- "--volume" && ok "--help" || bad "--help"

# 256K PEs (512x512): an octree frame whose node records carry home PEs above 65535 (bits
# 16..19 in the level byte), simulated on a 512x512 machine at MP-2 speeds, is the native image
SIM="${BIN:-bin}/mp2sim"
sed -e 's/^name = .*/name = mp2-256k/' -e 's/^pes = .*/pes = 262144/' \
    -e 's/^grid = .*/grid = 512x512/' sim/configs/mp2-64k.cfg >"$tmp/m256k.cfg"
if "$PWARP" --volume phantom:head --size 64 --pes 262144 --alg wto --threshold 10 --lb dynamic \
        -o "$tmp/big" >/dev/null 2>"$tmp/big.err" &&
   "$SIM" --machine "$tmp/m256k.cfg" "$tmp/big.trace" --quiet --image "$tmp/big.png" \
        2>>"$tmp/big.err" &&
   "${BIN:-bin}/tinspect" imgdiff "$tmp/big.png" "$tmp/big.native.png" --tol 0 >/dev/null; then
    ok "256K PEs: wto dynamic simulated = native"
else bad "256K PEs: wto dynamic simulated = native ($(cat "$tmp/big.err"))"; fi

echo "e2e_pwarp: $fails failed"
[ "$fails" -eq 0 ]
