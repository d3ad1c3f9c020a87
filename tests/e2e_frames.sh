#!/usr/bin/env bash
# The committed frame traces: regenerating them gives byte-identical files, and the simulator
# renders each to pwarp's native image within one grey level with no router collisions.
set -u
. "$(dirname "$0")/lib_e2e.sh"

BIN=$BIN bash tools/gen-frames.sh "$tmp/frames" 2>"$tmp/gen.log"
check "gen-frames runs" test $? -eq 0
for f in traces/frames/*; do
    check "regenerated $(basename "$f") is byte-identical" cmp -s "$f" "$tmp/frames/$(basename "$f")"
done
for f in "$tmp"/frames/*; do
    check "$(basename "$f") is committed" test -f "traces/frames/$(basename "$f")"
done
for tr in traces/frames/*.trace; do
    name=$(basename "$tr" .trace)
    "$BIN/mp2sim" "$tr" --quiet --stats "$tmp/$name.json" --image "$tmp/$name.png"
    check "$name simulates" test $? -eq 0
    check "$name equals the native image within 1" \
        "$BIN/tinspect" imgdiff "$tmp/$name.png" "traces/frames/$name.native.png" >/dev/null
    check "$name has no router collisions" grep -q '"router_collisions": 0[,}]' "$tmp/$name.json"
done
finish e2e_frames
