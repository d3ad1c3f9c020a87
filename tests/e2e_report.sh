#!/usr/bin/env bash
# End-to-end checks of the report and its inputs: mp2sim --pe-stats (its work column adds up
# to the profile's active PE-cycles) and --progress (stderr only); tinspect chart on tables
# (and its errors); tinspect report of a committed frame and of the static vs dynamic
# balancing diff (self-contained, deterministic, bad input); then, in headless Chromium
# (Debian's chromium; skipped with a message when it is not installed), the diff report
# renders without console errors, its inline script runs and sorts, and its screenshot is
# not blank (a blank page's is, so the check can fail).  E2E_MRBRAIN=1 adds the MR brain
# 128^3 report (needs `make data`); E2E_KEEP=DIR keeps the pages and screenshots.
set -u
. "$(dirname "$0")/lib_e2e.sh"
PNGSTAT=${PNGSTAT:-build/tests/pngstat}
F=traces/frames
S=head64_wto_t10_static_4k
D=head64_wto_t10_dynamic_4k

# ---- mp2sim: per-PE table and progress ----
for f in $S $D; do
    "$BIN/mp2sim" "$F/$f.trace" --quiet --stats "$tmp/$f.stats.json" --profile "$tmp/$f.prof" \
        --timeline "$tmp/$f.tl.json" --pe-stats "$tmp/$f.pe.tsv" 2>"$tmp/$f.err"
    check "$f runs" test $? -eq 0
done
check "pe-stats header" grep -qx $'pe\tx\ty\tpmem_high_water\tenabled_cycles' "$tmp/$D.pe.tsv"
check "pe-stats has a row per PE" test "$(grep -c '^[0-9]' "$tmp/$D.pe.tsv")" -eq 4096
work=$(awk -F'\t' '/^[0-9]/ {s += $5} END {printf "%d", s}' "$tmp/$D.pe.tsv")
active=$(awk -F'\t' 'NR > 3 && $6 + $7 > 0 {s += $5 * 4096 - $7} END {printf "%d", s}' "$tmp/$D.prof")
check "enabled cycles per PE add up to the active PE-cycles ($work = $active)" test "$work" = "$active"
hw=$(awk -F'\t' '/^[0-9]/ && $4 > m {m = $4} END {print m}' "$tmp/$D.pe.tsv")
check "the highest PMEM high water is the stats' ($hw)" grep -q "\"high_water_max\": $hw," "$tmp/$D.stats.json"

"$BIN/mp2sim" "$F/$S.trace" >"$tmp/plain.out" 2>"$tmp/plain.err"
"$BIN/mp2sim" "$F/$S.trace" --progress >"$tmp/prog.out" 2>"$tmp/prog.err"
check "--progress: stdout unchanged" cmp -s <(grep -v '^  host' "$tmp/plain.out") \
    <(grep -v '^  host' "$tmp/prog.out")
check "--progress: no progress without a terminal" test ! -s "$tmp/plain.err"
check "--progress: the last line on stderr" \
    grep -qE 'mp2sim: 26\.307 ms simulated, region -, [0-9.e+]+ PE-instructions/s, [0-9.]+ s host, done$' \
    "$tmp/prog.err"
"$BIN/mp2sim" "$F/$S.trace" --progress --quiet --profile "$tmp/q.prof" >"$tmp/q.out" 2>/dev/null
check "--progress never into the outputs" cmp -s "$tmp/q.prof" "$tmp/$S.prof"
check "--progress --quiet: nothing on stdout" test ! -s "$tmp/q.out"

# ---- tools/progress.sh ----
prog() { bash -c '. tools/progress.sh; progress_start cells 3; progress_step a; _pg_t0=$((SECONDS - 20)); progress_step b; progress_step c; progress_end'; }
PROGRESS=1 prog >"$tmp/pg.out" 2>"$tmp/pg.err"
check "progress.sh: nothing on stdout" test ! -s "$tmp/pg.out"
check "progress.sh: the first cell" grep -qx 'cells: \[1/3\] a; 2 more after it, time left not known yet' "$tmp/pg.err"
check "progress.sh: time left from the time per cell" \
    grep -qE '^cells: \[2/3\] b; 1 more after it, about 4[0-2]s left$' "$tmp/pg.err"
check "progress.sh: the last cell" grep -qE '^cells: \[3/3\] c; 0 more after it, about 1[01]s left$' "$tmp/pg.err"
check "progress.sh: the end" grep -qE '^cells: 3 done in 2[01]s$' "$tmp/pg.err"
PROGRESS=0 prog 2>"$tmp/pg0.err"
check "progress.sh: PROGRESS=0 hides it" test ! -s "$tmp/pg0.err"
prog 2>"$tmp/pgn.err"
check "progress.sh: not a terminal, no PROGRESS: nothing" test ! -s "$tmp/pgn.err"

# ---- tinspect chart ----
printf 'region\tcompute\tcomm\n# a comment\npps\t10\t0\nwarp\t30\t20\n' >"$tmp/bars.tsv"
"$BIN/tinspect" chart bar --stacked --title 'T <1>' -o "$tmp/bars.svg" <"$tmp/bars.tsv"
check "chart bar exit 0" test $? -eq 0
check "chart bar: four bars" test "$(grep -c 'class="bar"' "$tmp/bars.svg")" -eq 4
check "chart bar: title escaped" grep -q '>T &lt;1&gt;</text>' "$tmp/bars.svg"
check "chart bar: axis end" grep -q 'data-vmax="50"' "$tmp/bars.svg"
printf 'x\tactive\n0\t4\n1\t2\n2\t1\n' | "$BIN/tinspect" chart line --step --band 0:1:pps \
    --band 1:2:warp -o "$tmp/line.svg"
check "chart line: two bands and a line" test "$(grep -c 'class="band"' "$tmp/line.svg")" -eq 2
printf '1\t2\n3\t-\n' | "$BIN/tinspect" chart heatmap --cell 8 -o "$tmp/heat.svg"
check "chart heatmap: four cells" test "$(grep -o 'M[0-9.]* [0-9.]*h' "$tmp/heat.svg" | wc -l)" -eq 4
printf 'region\tcompute\npps\t1\nwarp\tlots\n' >"$tmp/badbars.tsv"
"$BIN/tinspect" chart bar "$tmp/badbars.tsv" -o "$tmp/bad.svg" 2>"$tmp/err"
check "chart: bad number exits 2" test $? -eq 2
check "chart: the message names file and line" \
    grep -qx "tinspect: $tmp/badbars.tsv:3: field 2: expected a number, found 'lots'" "$tmp/err"
check "chart: no output on error" test ! -e "$tmp/bad.svg"

# ---- tinspect report ----
"$BIN/pwarp" --volume phantom:head --size 64 --view 30,20,10 --alg wto --threshold 10 \
    --lb static --pes 4096 --native --progress -o "$tmp/render" >"$tmp/render.out" 2>"$tmp/render.err"
check "pwarp writes the render JSON" test -s "$tmp/render.json"
check "pwarp --progress: its stages on stderr" \
    bash -c "grep -qE '^pwarp: +[0-9.]+ s  octree build\$' '$tmp/render.err' && grep -qE '^pwarp: +[0-9.]+ s  done\$' '$tmp/render.err'"
check "pwarp --progress: not on stdout" bash -c "! grep -qE '^pwarp: +[0-9.]+ s ' '$tmp/render.out'"
rep=(--diff "$tmp/$S.prof" "$tmp/$D.prof" --stats "$tmp/$S.stats.json" --stats-b "$tmp/$D.stats.json"
     --timeline "$tmp/$S.tl.json" --timeline-b "$tmp/$D.tl.json" --render "$tmp/render.json"
     --pe-stats "$tmp/$S.pe.tsv" --pe-stats-b "$tmp/$D.pe.tsv")
"$BIN/tinspect" report "${rep[@]}" -o "$tmp/diff.html" 2>"$tmp/err"
check "report --diff exit 0" test $? -eq 0
check "report --diff: no messages" test ! -s "$tmp/err"
"$BIN/tinspect" report "${rep[@]}" -o "$tmp/diff2.html"
check "report is deterministic" cmp -s "$tmp/diff.html" "$tmp/diff2.html"
check "report: nothing from elsewhere (no src, link, url(), @import)" \
    bash -c "! grep -qiE '<script[^>]* src=|<link|url\\(|@import|<img|<iframe' '$tmp/diff.html'"
check "report: no address but the SVG namespace" \
    bash -c "! grep -oE 'https?://[^\" ]*' '$tmp/diff.html' | grep -qv '^http://www.w3.org/2000/svg\$'"
check "report: paired bars" grep -q 'data-series="compute" data-bar="1"' "$tmp/diff.html"
check "report: heatmaps before and after balancing" \
    bash -c "grep -q 'octree nodes per PE before balancing' '$tmp/diff.html' && grep -q 'after static balancing' '$tmp/diff.html'"
check "report: PMEM high water and work heatmaps" \
    bash -c "grep -q 'B PMEM high water per PE' '$tmp/diff.html' && grep -q 'B work per PE' '$tmp/diff.html'"
check "report: region bands on the timeline" grep -q 'class="band" data-label="balance"' "$tmp/diff.html"
check "report: the moved lines" grep -q '<table class="sortable moved" id="moved">' "$tmp/diff.html"
check "report: the balancing stage among the three lines that moved most" \
    grep -qE '<td class="n" data-v="[1-3]">[1-3]</td><td class="n" data-v="[0-9]+" style="background:#[0-9a-f]{6}">\+[0-9]+</td>.*2\.0 dynamic balancing' \
    "$tmp/diff.html"
"$BIN/tinspect" report "$F/$D.trace" "$tmp/$D.prof" --stats "$tmp/$D.stats.json" \
    --timeline "$tmp/$D.tl.json" -o "$tmp/one.html"
check "report of one run exit 0" test $? -eq 0
check "report: every trace line in the source view" \
    test "$(grep -c '^<tr><td class="n" data-v=' "$tmp/one.html")" -eq \
    "$(grep -c '^[0-9]' "$tmp/$D.prof")"
check "report: the header" grep -q '<th>SIMD efficiency</th><td>0.3797</td>' "$tmp/one.html"
"$BIN/tinspect" report "$F/$D.trace" "$tmp/$D.prof" --stats "$tmp/$S.stats.json" -o "$tmp/x.html" 2>"$tmp/err"
check "report: stats of another run exits 2" test $? -eq 2
check "report: says so in one line" \
    test "$(wc -l <"$tmp/err")" -eq 1 -a -n "$(grep 'not the same run' "$tmp/err")"
check "report: no output on error" test ! -e "$tmp/x.html"
"$BIN/tinspect" report "$F/$S.trace" "$tmp/$D.prof" -o "$tmp/x.html" 2>"$tmp/err"
check "report: a profile of another trace exits 2" test $? -eq 2

# ---- in the browser ----
# E2E_MRBRAIN=1 (and `make data`): also the MR brain 128^3 WtO frame, static vs dynamic
# balancing on 16K PEs (about a minute more), through the same browser checks.
brain=0
if [ "${E2E_MRBRAIN:-0}" = 1 ] && [ -f data/brain.256x256x109 ]; then
    for lb in static dynamic; do
        "$BIN/pwarp" --volume mrbrain --size 128 --pes 16384 --view 30,20,10 --alg wto \
            --threshold 10 --lb $lb -o "$tmp/brain_$lb" >/dev/null 2>"$tmp/brain_$lb.err" &&
            "$BIN/mp2sim" "$tmp/brain_$lb.trace" --quiet --stats "$tmp/brain_$lb.stats.json" \
                --profile "$tmp/brain_$lb.prof" --timeline "$tmp/brain_$lb.tl.json" \
                --pe-stats "$tmp/brain_$lb.pe.tsv" 2>>"$tmp/brain_$lb.err"
        check "MR brain 128^3 $lb frame runs" test $? -eq 0
    done
    b=brain
    "$BIN/tinspect" report --diff "$tmp/${b}_static.prof" "$tmp/${b}_dynamic.prof" \
        --stats "$tmp/${b}_static.stats.json" --stats-b "$tmp/${b}_dynamic.stats.json" \
        --timeline "$tmp/${b}_static.tl.json" --timeline-b "$tmp/${b}_dynamic.tl.json" \
        --render "$tmp/${b}_static.json" --render-b "$tmp/${b}_dynamic.json" \
        --pe-stats "$tmp/${b}_static.pe.tsv" --pe-stats-b "$tmp/${b}_dynamic.pe.tsv" \
        -o "$tmp/brain.html"
    check "MR brain report" test $? -eq 0
    brain=1
fi
chrome=$(command -v chromium || command -v chromium-browser || true)
if [ -z "$chrome" ]; then
    echo "e2e_report: chromium is not installed: browser checks skipped (apt-get install chromium)"
else
    run_chrome() { # run_chrome OUT.log ARGS... (a fresh profile each time, no network)
        local log=$1 prof
        shift
        prof=$(mktemp -d "$tmp/chrome.XXXXXX")
        timeout 120 "$chrome" --headless --no-sandbox --disable-gpu --disable-quic \
            --no-first-run --disable-background-networking --disable-component-update \
            --disable-sync --user-data-dir="$prof" --enable-logging=stderr --v=0 "$@" 2>"$log"
    }
    console_errors() { grep -E 'CONSOLE.*(Uncaught|Error)' "$1"; }
    # in_browser NAME PAGE.html A.prof: the page after its script (body[data-script=ok]);
    # sorting A's source view by cycles, twice (descending), puts the hottest line first;
    # no console errors; a screenshot that is not blank (kept as NAME.png)
    in_browser() {
        local name=$1 page=$2 prof=$3 maxc w h colours nonwhite
        sed 's|</body>|<script>var h=document.querySelectorAll("#source-a th")[3];h.click();h.click();document.body.setAttribute("data-first",document.querySelector("#source-a tbody tr").cells[3].textContent);</script></body>|' \
            "$page" >"$tmp/$name.sorted.html"
        run_chrome "$tmp/$name.dom.log" --dump-dom "file://$tmp/$name.sorted.html" >"$tmp/$name.dom.html"
        check "browser $name: the page loads" grep -q '<h1>mp2sim report' "$tmp/$name.dom.html"
        check "browser $name: the inline script ran" grep -q 'data-script="ok"' "$tmp/$name.dom.html"
        maxc=$(awk -F'\t' 'NR > 3 && $5 > m {m = $5} END {print m}' "$prof")
        check "browser $name: sorting puts the hottest line first ($maxc cycles)" \
            grep -q "data-first=\"$maxc\"" "$tmp/$name.dom.html"
        check "browser $name: no console errors" test -z "$(console_errors "$tmp/$name.dom.log")"
        run_chrome "$tmp/$name.shot.log" --window-size=1400,2000 --screenshot="$tmp/$name.png" "file://$page"
        check "browser $name: no console errors with the screenshot" \
            test -z "$(console_errors "$tmp/$name.shot.log")"
        read -r w h colours nonwhite < <("$PNGSTAT" "$tmp/$name.png" 2>/dev/null || echo 0 0 0 0)
        echo "e2e_report: $name screenshot ${w}x${h}, $colours colours, $nonwhite per mille not white"
        check "browser $name: screenshot taken" test "$w" -eq 1400 -a "$h" -eq 2000
        check "browser $name: screenshot not blank" test "$colours" -ge 64 -a "$nonwhite" -ge 30
        if [ -n "${E2E_KEEP:-}" ]; then cp "$tmp/$name.png" "$page" "$E2E_KEEP/"; fi
    }
    in_browser frames "$tmp/diff.html" "$tmp/$S.prof"
    [ $brain = 1 ] && in_browser mrbrain128 "$tmp/brain.html" "$tmp/brain_static.prof"
    printf '<html><body><p>x</p><script>undefinedFunction();</script></body></html>\n' >"$tmp/bad.html"
    run_chrome "$tmp/bad.log" --dump-dom "file://$tmp/bad.html" >/dev/null
    check "browser: a script error would be seen" console_errors "$tmp/bad.log" >/dev/null
    printf '<html><body></body></html>\n' >"$tmp/blank.html"
    run_chrome "$tmp/blank.log" --window-size=400,300 --screenshot="$tmp/blank.png" "file://$tmp/blank.html"
    read -r w h colours nonwhite < <("$PNGSTAT" "$tmp/blank.png" 2>/dev/null || echo 0 0 0 0)
    check "browser: a blank page's screenshot is blank" test "$w" -eq 400 -a "$colours" -le 2 -a "$nonwhite" -eq 0
fi
finish e2e_report
