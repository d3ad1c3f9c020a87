#!/usr/bin/env bash
# Runs every cmocka test binary given on the command line from the repository root, then the
# end-to-end scripts tests/e2e_*.sh.  Prints each suite's cmocka summary and a closing total.
set -u
pass=0
fail=0
failed=()
for t in "$@"; do
    echo "== $t"
    if "$t"; then pass=$((pass + 1)); else fail=$((fail + 1)); failed+=("$t"); fi
done
for s in tests/e2e_*.sh; do
    [ -f "$s" ] || continue
    echo "== $s"
    if BIN="${BIN:-bin}" bash "$s"; then pass=$((pass + 1)); else fail=$((fail + 1)); failed+=("$s"); fi
done
echo
[ ${#failed[@]} -gt 0 ] && printf 'FAILED: %s\n' "${failed[@]}"
echo "suites: $pass passed, $fail failed"
[ "$fail" -eq 0 ]
