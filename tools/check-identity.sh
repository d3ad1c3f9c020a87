#!/usr/bin/env bash
# check-identity.sh — the simulator of two builds on every committed trace, outputs compared
# byte for byte: exit status, stderr, stats JSON (less its "host" object, the only part that
# is not deterministic), profile TSV, end-state dump (.pmem, by content: see below) and, where
# the trace names an .output, the image PNG.  One line per trace, then "identity: N traces, M differ".  Then, if
# both folders hold pwarp, it regenerates a few frames with each (head phantom 64³, 1024 PEs,
# an oblique view so that the shear steps are exercised:
# wz, wt, wzo with --lb static, wto with --lb dynamic --precomposite) and compares every file
# written (.trace, .pmem, PNGs, the JSON less "host"): "identity: N frames, M differ".
# .pmem files are compared by what they hold (PE count, bytes per PE, CRC-32 of the memory
# and of the registers, as BIN_B's `tinspect pmem` reads them), not by their bytes: the file
# form (single stream or chunked) may differ between the builds; every other file byte for
# byte.
#   tools/check-identity.sh BIN_A BIN_B [OUTDIR]   (BIN_x: a folder holding mp2sim)
# Exit status 0 if no trace differs, 1 otherwise, 2 on bad arguments.
set -u
if [ $# -lt 2 ] || [ ! -x "$1/mp2sim" ] || [ ! -x "$2/mp2sim" ]; then
    echo "usage: tools/check-identity.sh BIN_A BIN_B [OUTDIR]   (each folder holds mp2sim)" >&2
    exit 2
fi
A=$1 B=$2
if [ ! -x "$B/tinspect" ]; then
    echo "check-identity: $B/tinspect is needed to compare .pmem contents" >&2
    exit 2
fi
out=${3:-}
if [ -z "$out" ]; then
    out=$(mktemp -d)
    trap 'rm -rf "$out"' EXIT
fi
mkdir -p "$out/a" "$out/b"

# stats JSON without the "host" member (jq keeps key order; -S would not be needed)
# two files the same? .pmem by content (BIN_B's reader takes both forms), the rest by bytes
same_file() {
    case $1 in
    *.pmem)
        [ -f "$1" ] && [ -f "$2" ] || return 1
        local ca cb
        ca=$("$B/tinspect" pmem "$1" 2>&1 | grep '^content:') || return 1
        cb=$("$B/tinspect" pmem "$2" 2>&1 | grep '^content:') || return 1
        [ "$ca" = "$cb" ] ;;
    *) cmp -s "$1" "$2" ;;
    esac
}

strip_host() { jq 'del(.host)' "$1" > "$1.nohost" 2>/dev/null || cp "$1" "$1.nohost"; }

run_one() { # BIN SIDE TRACE NAME
    local bin=$1 side=$2 t=$3 n=$4 d="$out/$2"
    local args=(--stats "$d/$n.json" --profile "$d/$n.prof" --dump "$d/$n.dump.pmem" --quiet)
    grep -q '^\.output' "$t" && args+=(--image "$d/$n.png")
    "$bin/mp2sim" "$t" "${args[@]}" > /dev/null 2> "$d/$n.stderr"
    echo $? > "$d/$n.rc"
    [ -f "$d/$n.json" ] && strip_host "$d/$n.json"
}

n=0 bad=0
for t in traces/*.trace traces/bench/*.trace traces/frames/*.trace; do
    [ -f "$t" ] || continue
    name=$(echo "${t#traces/}" | tr / _)
    name=${name%.trace}
    run_one "$A" a "$t" "$name"
    run_one "$B" b "$t" "$name"
    diffs=()
    for ext in rc stderr json.nohost prof dump.pmem png; do
        fa="$out/a/$name.$ext" fb="$out/b/$name.$ext"
        if [ -f "$fa" ] || [ -f "$fb" ]; then
            same_file "$fa" "$fb" || diffs+=("$ext")
        fi
    done
    n=$((n + 1))
    files=""
    for ext in json prof dump.pmem png; do
        [ -f "$out/a/$name.$ext" ] && files="$files${files:+ }$ext"
    done
    if [ ${#diffs[@]} -eq 0 ]; then
        printf '%-48s same (exit %s; %s)\n' "$t" "$(cat "$out/a/$name.rc")" "$files"
    else
        printf '%-48s DIFFERS: %s\n' "$t" "${diffs[*]}"
        bad=$((bad + 1))
    fi
done
echo "identity: $n traces, $bad differ"

fbad=0
if [ -x "$A/pwarp" ] && [ -x "$B/pwarp" ]; then
    A=$(cd "$A" && pwd) B=$(cd "$B" && pwd)
    fn=0
    while read -r name args; do
        for side in a b; do
            bin=$A
            [ $side = b ] && bin=$B
            mkdir -p "$out/frames/$side"
            # the same relative prefix on both sides: the JSON names the files it wrote
            (cd "$out/frames/$side" && "$bin/pwarp" --volume phantom:head --size 64 --pes 1024 \
                --view 30,20,10 $args -o "$name" > "$name.stdout" 2> "$name.stderr"; echo $? > "$name.rc")
            for j in "$out/frames/$side/$name".json "$out/frames/$side/$name".*.json; do
                [ -f "$j" ] && strip_host "$j"
            done
        done
        diffs=() files=()
        for f in $(cd "$out/frames/a" && ls "$name".* | grep -v -e '\.json$' -e '\.stdout$'); do
            files+=("${f#$name.}")
            same_file "$out/frames/a/$f" "$out/frames/b/$f" || diffs+=("${f#$name.}")
        done
        fn=$((fn + 1))
        if [ ${#diffs[@]} -eq 0 ]; then
            printf '%-48s same (exit %s; %s)\n' "pwarp $name" "$(cat "$out/frames/a/$name.rc")" \
                "${files[*]}"
        else
            printf '%-48s DIFFERS: %s\n' "pwarp $name" "${diffs[*]}"
            fbad=$((fbad + 1))
        fi
    done <<'EOF2'
head64_wz_1k --alg wz
head64_wt_1k --alg wt
head64_wzo_t10_static_1k --alg wzo --threshold 10 --lb static
head64_wto_t10_dynamic_precomp_1k --alg wto --threshold 10 --lb dynamic --precomposite
EOF2
    echo "identity: $fn frames, $fbad differ"
fi
[ "$bad" -eq 0 ] && [ "$fbad" -eq 0 ]
