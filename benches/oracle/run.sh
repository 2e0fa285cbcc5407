#!/bin/sh
# The Python oracle against armscript (issue 26, item 1): first that both
# plan Figures 7 and 9 step for step alike (at the paper's increments and at
# 0.5 mm, and at other counts), then the two timed on the same moves, each
# as a whole process: `arm run` (the check in the built-in world, then the
# run on the simulator) of REPEAT passes of the line, against line.py
# planning the same REPEAT lines. Needs python3 (3.11: tomllib) and a built
# `arm` (ARM=..., default target/release/arm). Run from the repository;
# ONLY_SAME=1: the equality alone (tests/oracle.rs).
set -eu
ARM=${ARM:-target/release/arm}
REPEAT=${REPEAT:-200}
ORACLE=benches/oracle/line.py
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

script() { # fig n d [repeat]
    case $1 in
    fig7) start="joints shoulder=41 elbow=111.32"; line="hmove z=-10 dx=$3 count=$2" ;;
    fig9) start="joints shoulder=41.92 elbow=89.48"; line="vmove down dz=${3#-} x=250 count=$2" ;;
    esac
    # Home first each time: the joint move keeps the hand's pitch.
    printf 'repeat %s {\n  home\n  turn -30\n  %s\n  %s\n}\n' "${4:-1}" "$start" "$line"
}

fails=0
for case in "fig7 10 5" "fig7 190 0.5" "fig7 95 1" "fig7 40 2.5" \
    "fig9 11 -10" "fig9 210 -0.5" "fig9 100 -1" "fig9 40 -2.5"; do
    set -- $case
    script "$1" "$2" "$3" >"$tmp/s.arm"
    "$ARM" run "$tmp/s.arm" --trace "$tmp/t.csv" >/dev/null
    # The trace's step commands after the turn: the joint move, then the line.
    tail -n +3 "$tmp/t.csv" | cut -d, -f3-8 >"$tmp/ours"
    python3 "$ORACLE" "$1" "$2" --d "$3" >"$tmp/oracle"
    if cmp -s "$tmp/ours" "$tmp/oracle"; then
        echo "same: $1, $2 increments of $3 mm ($(wc -l <"$tmp/ours") commands)"
    else
        echo "DIFFERENT: $1, $2 increments of $3 mm"
        diff "$tmp/ours" "$tmp/oracle" | head -5
        fails=1
    fi
done
[ $fails = 0 ] || exit 1
[ -z "${ONLY_SAME:-}" ] || exit 0

# The same moves timed: REPEAT lines of each figure at 0.5 mm.
for fig in "fig7 190 0.5" "fig9 210 -0.5"; do
    set -- $fig
    script "$1" "$2" "$3" "$REPEAT" >"$tmp/$1.arm"
    t0=$(date +%s%N)
    "$ARM" run "$tmp/$1.arm" >/dev/null
    t1=$(date +%s%N)
    python3 "$ORACLE" "$1" "$2" --d "$3" --repeat "$REPEAT" >/dev/null
    t2=$(date +%s%N)
    echo "$1: $REPEAT x $2 increments: arm run $(( (t1 - t0) / 1000000 )) ms, the oracle $(( (t2 - t1) / 1000000 )) ms"
done
