#!/usr/bin/env bash
# The layering of the code, checked on the built objects ($BUILD, default build/) and the
# sources: which unit may use which.  A unit "needs" another when one of its undefined
# symbols is defined there (nm).
#   - the formats (ISA tables, program, trace text, .pmem, profile, machine config, utilities)
#     need nothing of the machine or the renderer, and bin/tinspect holds none of the machine
#   - the PE array and the ACU do not call back into the machine's driver (sim/sim.c)
#   - the native renderer (render/*.c) needs nothing of the SIMD program generator
#   - the generator's layers: emit < gen_blocks < the stage files < gen_frame, each needing
#     only those below it (no stage needs another stage)
set -u
. "$(dirname "$0")/lib_e2e.sh"
BUILD=${BUILD:-build}

# an object's defined (KIND def) or undefined (undef) symbols, sorted, in a file named by
# symfile KIND OBJECT in $REPLY; load_symbols OBJECT... fills those files with two nm runs
# (each nm run costs about a tenth of a second: one per object and kind would take seconds)
mkdir -p "$tmp/nm"
symfile() { REPLY="$tmp/nm/${2//\//_}.$1"; [ -f "$REPLY" ] || : >"$REPLY"; }
load_symbols() {
    local objs=() o k
    for o in "$@"; do [ -f "$o" ] && objs+=("$o"); done
    [ ${#objs[@]} -gt 0 ] || return 0
    # nm -A: "OBJECT:ADDRESS TYPE NAME", and "OBJECT: U NAME" for an undefined one
    { nm -A --defined-only "${objs[@]}" | awk '$2 ~ /^[TDBRCVW]$/ {print "def", $1, $3}'
      nm -A -u "${objs[@]}" | awk '{print "undef", $1, $NF}'; } 2>/dev/null |
    awk -v dir="$tmp/nm" '{ o = $2; sub(/:[^:]*$/, "", o); gsub(/\//, "_", o)
                            print $3 > (dir "/" o "." $1) }'
    for o in "${objs[@]}"; do
        for k in def undef; do
            symfile "$k" "$o"
            sort -u -o "$REPLY" "$REPLY"
        done
    done
}
# needs A B...: A's undefined symbols that one of B... defines, one per line
needs() {
    local a=$1 b ua
    shift
    local defs=()
    symfile undef "$a"
    ua=$REPLY
    for b in "$@"; do
        [ "$b" = "$a" ] && continue
        symfile def "$b"
        defs+=("$REPLY")
    done
    sort -u "${defs[@]}" | comm -12 "$ua" -
}
# none_needed NAME A... -- B...: no A needs any B
none_needed() {
    local name=$1
    shift
    local as=() bs=() seen=0 x
    for x in "$@"; do
        if [ "$x" = -- ]; then seen=1; elif [ $seen = 0 ]; then as+=("$x"); else bs+=("$x"); fi
    done
    local out="" a
    for a in "${as[@]}"; do
        [ -f "$a" ] || { out="$out missing:$a"; continue; }
        local got
        got=$(needs "$a" "${bs[@]}" | tr '\n' ' ')
        [ -n "$got" ] && out="$out $(basename "$a"):$got"
    done
    [ -z "$out" ] || echo "  $name:$out"
    [ -z "$out" ]
}

S=$BUILD/sim R=$BUILD/render G=$BUILD/render/gen
fmt=("$S/isa.o" "$S/util.o" "$S/program.o" "$S/trace.o" "$S/pmem.o" "$S/profile.o" "$S/config.o"
     "$S/json.o" "$S/pestats.o")
machine=("$S/sim.o" "$S/fault.o" "$S/pe.o" "$S/acu.o" "$S/stats.o" "$S/event.o" "$S/xnet.o"
         "$S/router.o" "$S/reduce.o")
native=()
# Objects of the sources that exist (a build folder may still hold objects of moved files).
for f in render/*.c; do [ "$f" = render/main.c ] || native+=("$R/$(basename "${f%.c}").o"); done
gen=()
for f in render/gen/*.c; do gen+=("$G/$(basename "${f%.c}").o"); done
stages=("$G/gen_stages.o" "$G/gen_octree.o" "$G/gen_precomp.o" "$G/gen_balance.o")
load_symbols "${fmt[@]}" "${machine[@]}" "${native[@]}" "${gen[@]}"

check "formats need nothing of the machine or the renderer" \
    none_needed formats "${fmt[@]}" -- "${machine[@]}" "${native[@]}" "${gen[@]}"
check "the PE array, the ACU and the fault record do not call sim/sim.c" \
    none_needed pe "$S/pe.o" "$S/acu.o" "$S/fault.o" -- "$S/sim.o"
check "the native renderer needs nothing of the generator" \
    none_needed native "${native[@]}" -- "${gen[@]}"
check "the emitter needs no generator file" none_needed emit "$G/emit.o" -- "${gen[@]}"
check "the building blocks need no stage and not the frame driver" \
    none_needed blocks "$G/gen_blocks.o" -- "${stages[@]}" "$G/gen_frame.o"
check "no stage needs another stage or the frame driver" \
    none_needed stages "${stages[@]}" -- "${stages[@]}" "$G/gen_frame.o"

machine_syms() { nm "$BIN/tinspect" | awk '$2 ~ /^[Tt]$/ {print $3}' |
    grep -E '^(sim_|pe_op_|pe_init|acu_op_|stats_|net_new|mp2_exec)' ; }
check "bin/tinspect holds no machine code" test -z "$(machine_syms)"

# sources: the same rules on #include lines
inc_rule() { # NAME HEADER-REGEX FILES...: none of FILES includes a matching header
    local name=$1 re=$2
    shift 2
    local hits
    hits=$(grep -lE "#include \"($re)\"" "$@" 2>/dev/null | tr '\n' ' ')
    [ -z "$hits" ] || echo "  $name: $hits"
    [ -z "$hits" ]
}
check "formats include no machine header" inc_rule formats \
    'mp2/(sim|stats|pe|acu|net|event)\.h' sim/isa.c sim/util.c sim/program.c sim/trace.c \
    sim/pmem.c sim/profile.c sim/config.c include/mp2/trace.h include/mp2/profile.h \
    include/mp2/machine.h include/mp2/isa.h include/mp2/util.h
native_src=()
for f in render/*.c; do [ "$f" = render/main.c ] || native_src+=("$f"); done
check "the native renderer includes nothing of the generator" inc_rule native \
    'mp2/(emit|gen)\.h|gen_internal\.h|gen/.*' "${native_src[@]}" include/mp2/volume.h \
    include/mp2/view.h include/mp2/classify.h include/mp2/octree.h include/mp2/balance.h \
    include/mp2/layout.h include/mp2/warp.h include/mp2/sample.h
check "tinspect includes no machine header" inc_rule tinspect 'mp2/(sim|stats|pe|acu|net)\.h' \
    tools/*.c

finish e2e_layout
