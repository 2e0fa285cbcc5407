#!/usr/bin/env bash
# firmware/test.sh: builds the firmware, the harness (arm-hil) and `arm`, then
# checks the firmware on simavr against the in-process simulator and the
# emulator: the search-and-grasp on the paper's worlds, both cans, the
# built-in world and 20 generated worlds (same report, pose, held, final
# counters and step trace), the documented replies to corrupted, repeated
# and out-of-order lines (line for line against `arm board`), a reset
# mid-run (the host stops, then refuses to move until `arm zero`), the
# emergency stop and STOP mid-motion, and determinism. Protocol version 2
# (version 3, the host's default, is every grasp's above): a guarded stop with
# commands queued, STOP and a reset with commands queued, a corpus of v2
# lines line for line against the emulator, and the gap between queued
# commands' steps at real-time pace. Issue 25: STOP's latency, homing (raw
# HOME lines, and `arm home` from five random start poses followed by the
# grasp), a stall through the host and the unhomed refusal, the receive
# ring and the USART's own FIFO overrunning (bytes arrive at the baud's
# pace), the drivers' timing, the static assertion, `make flash`.
#
# Environment: ARM=path uses that `arm` instead of building a release one;
# HIL_PROFILE=debug builds the harness without optimisation (quicker to
# build, slower to run). Needs gcc-avr avr-libc simavr libsimavr-dev libelf-dev.
#
# The firmware's variants are built once each, side by side, while cargo
# builds the harness (a member of the main workspace: in CI it links the
# library `cargo test` built). The checks then run in three groups at once,
# each in a subshell with its own harnesses and state folder: two of the
# simulator-bound grasps (a core each) and one of the probes and the checks
# at real-time pace, which mostly wait.
set -euo pipefail
cd "$(dirname "$0")"
FW=$PWD
TOP=$(cd .. && pwd)
export CARGO_BUILD_JOBS=${CARGO_BUILD_JOBS:-1}
export CARGO_TERM_COLOR=never
WORK=$(mktemp -d)
GRASP=$TOP/scripts/search_and_grasp.arm
passed=0
failed=0
HIL_PID=

# The harness and emulator a group (or the builds) started.
stop_procs() {
  if [ -n "$HIL_PID" ]; then
    kill -INT "$HIL_PID" 2>/dev/null || true
    wait "$HIL_PID" 2>/dev/null || true
  fi
  if [ -n "${EMU_PID:-}" ]; then
    kill -INT "$EMU_PID" 2>/dev/null || true
    wait "$EMU_PID" 2>/dev/null || true
  fi
}
cleanup() {
  stop_procs
  for p in "${GROUP_PIDS[@]}"; do
    kill "$p" 2>/dev/null || true
  done
  wait 2>/dev/null || true
  [ -n "${KEEP:-}" ] && echo "kept $WORK" || rm -rf "$WORK"
}
GROUP_PIDS=()
trap cleanup EXIT

pass() {
  passed=$((passed + 1))
  echo "ok     $1"
}
fail() {
  failed=$((failed + 1))
  echo "FAILED $1"
  shift
  for f in "$@"; do
    [ -f "$f" ] && sed 's/^/       | /' "$f" | head -20
  done
  return 0
}

# start_hil NAME [arm-hil args…]: the harness on $WORK/NAME.link, its
# summary in $WORK/NAME.out once stopped.
start_hil() {
  local name=$1
  shift
  LINK=$WORK/$name.link
  "$HIL" --firmware "${HIL_ELF:-$FW/build/armscript.elf}" --link "$LINK" --transcript "$WORK/$name.tr" "$@" \
    >"$WORK/$name.out" 2>"$WORK/$name.err" &
  HIL_PID=$!
  for _ in $(seq 500); do
    grep -q '^link ' "$WORK/$name.out" 2>/dev/null && return 0
    sleep 0.01
  done
  echo "arm-hil did not start:" >&2
  cat "$WORK/$name.err" >&2
  return 1
}

stop_hil() {
  kill -INT "$HIL_PID"
  wait "$HIL_PID" || true
  HIL_PID=
}

# wait_for FILE PATTERN: until the pattern appears (at most 20 s).
wait_for() {
  for _ in $(seq 2000); do
    grep -q "$2" "$1" 2>/dev/null && return 0
    sleep 0.01
  done
  return 1
}

# The sum of a trace's step columns: where the arm ends from home.
trace_counters() {
  awk -F, 'NR > 1 { for (i = 3; i <= 8; i++) s[i] += $i }
    END { printf "%d %d %d %d %d %d\n", s[3], s[4], s[5], s[6], s[7], s[8] }' "$1"
}

# Two traces' motions are the same: every column but the last, `t` (a
# board's t is on its own link's clock, the simulator's on the profile's).
same_steps() {
  cmp -s <(cut -d, -f1-13 "$1") <(cut -d, -f1-13 "$2")
}

# grasp NAME [WORLD]: the search and grasp on the firmware and on the
# simulator, compared; with the profile $PROFILE when it is set.
grasp() {
  local name=$1 world=${2:-}
  local wargs=() pargs=()
  [ -n "$world" ] && wargs=(--world "$world")
  [ -n "${PROFILE:-}" ] && pargs=(--profile "$PROFILE")
  # HILARGS: more arm-hil arguments; PREP=home: `arm home` (then `arm
  # where` must say counters 0) instead of `arm zero`.
  # shellcheck disable=SC2086
  start_hil "$name" "${wargs[@]}" "${pargs[@]}" ${HILARGS:-}
  if [ "${PREP:-}" = home ]; then
    "$ARM" home --port "$LINK" "${pargs[@]}" >"$WORK/$name.home" 2>&1 || true
    "$ARM" where --port "$LINK" "${pargs[@]}" >"$WORK/$name.where" 2>&1 || true
  else
    "$ARM" zero --port "$LINK" >/dev/null
  fi
  local cb=0 cs=0
  # HOSTARGS: e.g. `--protocol 1`.
  # shellcheck disable=SC2086
  "$ARM" run "$GRASP" "${pargs[@]}" --port "$LINK" ${HOSTARGS:-} --json --trace "$WORK/$name.board.csv" \
    >"$WORK/$name.board.json" 2>"$WORK/$name.board.err" || cb=$?
  stop_hil
  "$ARM" run "$GRASP" "${pargs[@]}" "${wargs[@]}" --json --trace "$WORK/$name.sim.csv" \
    >"$WORK/$name.sim.json" 2>"$WORK/$name.sim.err" || cs=$?
  local why=
  # A board cannot know what it holds (HELLO says held=0): the host's
  # `held` is null there, and the harness's world model says instead.
  local sim_held board_held
  sim_held=$(sed -n 's/.*"held":\("[^"]*"\|null\).*/\1/p' "$WORK/$name.sim.json" | tr -d '"')
  [ "$sim_held" = null ] && sim_held=-
  board_held=$(sed -n 's/^held //p' "$WORK/$name.out")
  # duration_s is on each one's own link's clock.
  strip() { sed 's/"held":\("[^"]*"\|null\),\?//; s/"duration_s":[^,}]*,\?//' "$1"; }
  [ "$cb" = "$cs" ] || why="exit $cb on the firmware, $cs on the simulator"
  [ -z "$why" ] && ! diff <(strip "$WORK/$name.board.json") <(strip "$WORK/$name.sim.json") >/dev/null &&
    why="the JSON results differ"
  [ -z "$why" ] && ! same_steps "$WORK/$name.board.csv" "$WORK/$name.sim.csv" && why="the step traces differ"
  [ -z "$why" ] && [ "$board_held" != "$sim_held" ] && why="held: $board_held on the firmware, $sim_held on the simulator"
  local c_hil c_sim
  c_hil=$(sed -n 's/^counters //p' "$WORK/$name.out")
  c_sim=$(trace_counters "$WORK/$name.sim.csv")
  [ -z "$why" ] && [ "$c_hil" != "$c_sim" ] && why="final counters: $c_hil on the firmware, $c_sim on the simulator"
  # Every tick of every motion where machine::interpolate puts it.
  local ticks
  ticks=$(sed -n 's/^ticks \([0-9]*\) checked against the interpolation, 0 off, 0 unasked$/\1/p' "$WORK/$name.out")
  [ -z "$why" ] && { [ -z "$ticks" ] || [ "$ticks" = 0 ]; } &&
    why="ticks off the interpolation: $(grep '^ticks' "$WORK/$name.out"; grep 'interpolation says' "$WORK/$name.err")"
  local rows
  rows=$(($(wc -l <"$WORK/$name.sim.csv") - 1))
  if [ -z "$why" ]; then
    pass "grasp $name: same result ($(tr -d '\n' <"$WORK/$name.sim.json" | sed 's/.*"report":\({[^}]*}\).*/\1/'), held $sim_held, counters $c_hil, $rows step commands equal, $ticks ticks on the interpolation"
  else
    fail "grasp $name: $why" "$WORK/$name.board.err" "$WORK/$name.sim.err" "$WORK/$name.board.json" "$WORK/$name.sim.json"
  fi
}

started=$(date +%s)
# The shipped build (build/, what `make flash` writes) and the variants the
# checks need, each once, in the background: homing switches on M1…M3
# (0x07) and on every motor (0x3F), and a step interrupt that starves the
# receiver.
variant() {
  local name=$1
  shift
  make -s BUILD="$WORK/fw-$name" EXTRA_CFLAGS="$*" "$WORK/fw-$name/armscript.elf" &&
    cp "$WORK/fw-$name/armscript.elf" "$WORK/$name.elf"
}
make -s &
make_pids=($!)
variant home -DENDSTOPS=0x07 &
make_pids+=($!)
variant home6 -DENDSTOPS=0x3F &
make_pids+=($!)
variant starve -DMIN_OCR1A=28 -DSTARVE_OK &
make_pids+=($!)
profile=${HIL_PROFILE:-release}
if [ "$profile" = release ]; then
  (cd "$TOP" && cargo build --release --locked -q -p arm-hil)
else
  # The main crate's debug profile: the library `cargo test` built there is
  # used again (CI).
  (cd "$TOP" && cargo build --locked -q -p arm-hil)
fi
HIL=$TOP/target/$profile/arm-hil
PROBE=$TOP/target/$profile/hil-probe
if [ -z "${ARM:-}" ]; then
  (cd "$TOP" && cargo build --release --locked -q --bin arm)
  ARM=$TOP/target/release/arm
fi
for p in "${make_pids[@]}"; do
  wait "$p"
done
built=$(date +%s)
echo "built in $((built - started)) s: $(avr-size build/armscript.elf | tail -1 | awk '{print "text " $1 " data " $2 " bss " $3}')"

# The named worlds with the built-in RM-101 profile (the paper's sonar line)
# and with firmware/board.toml (the same arm, the sonar line of a board that
# counts exact 10 µs units: the echo then arrives at the physical time of
# flight, 2d/c).
check_worlds() {
for PROFILE in "" "$FW/board.toml"; do
  tag=${PROFILE:+-board}
  grasp "builtin$tag"
  for w in paper-a paper-b paper-c can-53 can-74; do
    grasp "$w$tag" "$TOP/scripts/worlds/$w.toml"
  done
done
}

# Version 1 still works: a host that speaks only version 1 to the firmware.
check_v1() {
HOSTARGS="--protocol 1" grasp paper-b-v1 "$TOP/scripts/worlds/paper-b.toml"
if grep -q ' > [0-9]* HELLO 1\*' "$WORK/paper-b-v1.tr" &&
  ! grep -E ' > [0-9]+ [SQ]' "$WORK/paper-b-v1.tr" | grep -qvE ' (STEP|SENSE|STOP)( |\*)'; then
  pass "the paper-b-v1 grasp spoke version 1 throughout (HELLO 1, STEP/DONE)"
else
  fail "the version-1 grasp did not speak version 1" "$WORK/paper-b-v1.tr"
fi
}

# 20 generated worlds, with the board's profile (its physical line: a near
# face 140 mm from the sensor counts 80, far beyond the 200 µs blanking).
check_genb() {
PROFILE=$FW/board.toml
for i in $(seq 0 19); do
  grasp "gen-$i" "$WORK/gen-$i.toml"
done
}

# The same 20 worlds with the default profile (the built-in RM-101, the
# paper's sonar line): its count 20 (the firmware's 200 µs blanking, the
# burst itself) is 134 mm from the sensor, 252 mm from the waist, below the
# documented 260 mm; gen-5's and gen-10's near faces count 27 and 29 under
# it (docs/firmware.md, "Ultrasonic ranging"). All 20 must agree.
check_genr() {
PROFILE=
for i in $(seq 0 19); do
  grasp "gen-$i-rm101" "$WORK/gen-$i.toml"
done
}

# Determinism: the same grasp twice makes the same motions with the same
# ends, each direction of the line in the same order. With version 2 how far
# the host runs ahead of the board (where the heartbeats fall among the
# lines, and how many queued commands a stop discards: K, with the numbers
# after them) depends on the host's own timing; what moves does not. So
# sequence numbers, heartbeats and the discarded commands are left out.
check_det() {
det_view() {
  awk '{ sub(/\*[0-9A-F][0-9A-F][0-9A-F][0-9A-F]$/, ""); sub(/boot=[0-9A-F]*/, "") }
    $2 == "<" && $4 == "K" { k[$3] = 1 }
    { n++; d[n] = $2; q[n] = $3; w[n] = $4; $1 = ""; $2 = ""; $3 = ""; b[n] = $0 }
    END {
      for (pass = 1; pass <= 2; pass++)
        for (i = 1; i <= n; i++) {
          if ((pass == 1) != (d[i] == ">") || (q[i] in k) || w[i] == "BUSY") continue
          print d[i] b[i]
        }
    }' "$1"
}
PROFILE=
grasp det-1 "$TOP/scripts/worlds/paper-b.toml" >/dev/null
grasp det-2 "$TOP/scripts/worlds/paper-b.toml" >/dev/null
if diff <(det_view "$WORK/det-1.tr") <(det_view "$WORK/det-2.tr") >"$WORK/det.diff"; then
  pass "deterministic: two grasps on paper-b make the same $(det_view "$WORK/det-1.tr" | grep -c '^>') commands with the same ends"
else
  fail "the same grasp twice gave different lines" "$WORK/det.diff"
fi
}

# The protocol, line for line against the emulator (docs/protocol.md): no
# session, versions, repeats, gaps, bad checksums, malformed lines, limits.
check_proto() {
cat >"$WORK/corpus" <<'EOF'
WAIT 100
LINE 5 SENSE
LINE 5 HELLO 4
LINE 100 HELLO 1
LINE 100 SENSE
LINE 102 SENSE
LINE 101 SENSE
LINE 101 SENSE
RAW 102 SENSE*0000
RAW 102 SENSE
RAW 102 SENSE*12G4
RAW 102 SENSÉ*0000
LINE 102 DANCE
LINE 102 SENSE
LINE 103 STEP 10 1 2
LINE 104 STEP 10 1 2 3 4 5 x
LINE 105 STEP 0 1 2 3 4 5 6
LINE 106 STEP 10 40000 0 0 0 0 0
LINE 107 STEP 10 1099511627777 0 0 0 0 0
LINE 108 STEP 10 -1099511627776 0 0 0 0 0
LINE 109 STEP 99999999999 0 0 0 0 0 0
LINE 110 STEP 10 0 0 0 0 0 0 AAAAA
LINE 111 STEP 10 0 0 0 0 0 0 AAAA extra
LINE 112 GRIP 10
LINE 113 GRIP 10 +5 f
LINE 114 GRIP 10 -5
LINE 115 STEP 20 3 -2 1 0 0 5
LINE 115 STEP 20 3 -2 1 0 0 5
LINE 116 STEP 20 00003 -0 +2 0 0 -0005 5555
LINE 117 STOP
LINE 118 RANGE
LINE 119 DANCE%
LINE 120   SENSE
LINE 0 SENSE
LINE 65536 SENSE
LINE x SENSE
LINE
BYTES 250 a
BYTES 202 a
LINE 121 HELLO 1
LINE 121 HELLO 1
LINE 65535 HELLO 1
LINE 1 SENSE
LINE 2 STEP 20 -3 2 -1 0 0 0
LINE 3 STOP
EOF
# A WAIT after every line: the firmware answers within simulated
# milliseconds, the emulator at once; order, not timing, is compared.
awk '{ print } !/^WAIT/ { print "WAIT 40" }' "$WORK/corpus" >"$WORK/corpus.timed"
echo "WAIT 300" >>"$WORK/corpus.timed"
normalise() { grep -v ' BOOT ' "$1" | sed -e 's/\*[0-9A-F]\{4\}$//' -e 's/boot=[0-9A-F]*/boot=B/' -e 's/BOOT [0-9A-F]*/BOOT B/' -e 's/held=[01]/held=H/'; }
start_hil proto
"$PROBE" "$LINK" <"$WORK/corpus.timed" >"$WORK/proto.fw" 2>&1 || true
stop_hil
"$ARM" board --link "$WORK/emu.link" --time-scale 0 >"$WORK/emu.out" 2>"$WORK/emu.err" &
EMU_PID=$!
wait_for "$WORK/emu.out" '^link ' || true
"$PROBE" "$WORK/emu.link" <"$WORK/corpus.timed" >"$WORK/proto.emu" 2>&1 || true
kill -INT "$EMU_PID"
wait "$EMU_PID" || true
EMU_PID=
if diff <(normalise "$WORK/proto.fw") <(normalise "$WORK/proto.emu") >"$WORK/proto.diff" &&
  [ "$(wc -l <"$WORK/proto.fw")" -ge 40 ]; then
  pass "protocol: the firmware's $(wc -l <"$WORK/proto.fw") replies to $(grep -vc '^WAIT' "$WORK/corpus") lines equal the emulator's"
else
  fail "protocol: the firmware and the emulator answer differently (< firmware, > emulator)" "$WORK/proto.diff"
fi
# Every reply's checksum is right, and the documented ones are there.
bad_crc=$(python3 - "$WORK/proto.fw" <<'EOF' 2>/dev/null || echo "?"
import sys
def crc(b):
    c = 0xFFFF
    for x in b:
        c ^= x << 8
        for _ in range(8):
            c = ((c << 1) ^ 0x1021) & 0xFFFF if c & 0x8000 else (c << 1) & 0xFFFF
    return c
bad = 0
for l in open(sys.argv[1], 'rb').read().splitlines():
    body, _, ck = l.rpartition(b'*')
    bad += int(ck, 16) != crc(body)
print(bad)
EOF
)
if [ "$bad_crc" = 0 ] && grep -q '^0 ERR crc a bad checksum (sent 0000, computed' "$WORK/proto.fw" &&
  grep -q '^101 SENSE 0\*' "$WORK/proto.fw" && [ "$(grep -c '^101 SENSE 0\*' "$WORK/proto.fw")" = 2 ] &&
  grep -q '^102 ERR seq expected 101 (or 100 again)' "$WORK/proto.fw" &&
  grep -q '^5 ERR nosession' "$WORK/proto.fw"; then
  pass "protocol: good checksums; bad CRC -> 0 ERR crc, repeat -> the stored reply, gap -> ERR seq, no HELLO -> ERR nosession"
else
  fail "protocol: a documented reply is missing or a checksum is wrong ($bad_crc bad)" "$WORK/proto.fw"
fi
}

# Version 2, line for line against the emulator: compact commands and
# replies, the Q rule, repeats within the window, malformed compact words,
# limits, a version-1 STEP in a version-2 session, and S/Q in a version-1
# session. Each motion is a few ticks at speed 20, done before the next line.
check_proto2() {
cat >"$WORK/corpus2" <<'EOF2'
WAIT 100
LINE 200 HELLO 2
LINE 201 SK300000
LINE 202 QK030000
LINE 202 QK030000
LINE 201 SK300000
LINE 203 QK000002 FFFF
LINE 204 QK100000
LINE 205 SK500000
LINE 206 SENSE
LINE 207 QK100000
LINE 206 SENSE
LINE 208 STEP 20 1 0 0 0 0 0
LINE 209 Q0100000
LINE 206 SENSE
LINE 210 SK00000
LINE 211 SKP100000
LINE 212 SKoooo000000
LINE 213 SK300000 AAAAA
LINE 214 S
LINE 215 SK400000
LINE 199 SK100000
LINE 217 SK100000
LINE 216 QK400000
LINE 217 QK100000
LINE 300 HELLO 1
LINE 301 SK100000
EOF2
awk '{ print } !/^WAIT/ { print "WAIT 40" }' "$WORK/corpus2" >"$WORK/corpus2.timed"
echo "WAIT 300" >>"$WORK/corpus2.timed"
start_hil proto2
"$PROBE" "$LINK" <"$WORK/corpus2.timed" >"$WORK/proto2.fw" 2>&1 || true
stop_hil
"$ARM" board --link "$WORK/emu2.link" --time-scale 0 >"$WORK/emu2.out" 2>"$WORK/emu2.err" &
EMU_PID=$!
wait_for "$WORK/emu2.out" '^link ' || true
"$PROBE" "$WORK/emu2.link" <"$WORK/corpus2.timed" >"$WORK/proto2.emu" 2>&1 || true
kill -INT "$EMU_PID"
wait "$EMU_PID" || true
EMU_PID=
if diff <(normalise "$WORK/proto2.fw") <(normalise "$WORK/proto2.emu") >"$WORK/proto2.diff" &&
  [ "$(wc -l <"$WORK/proto2.fw")" -ge 26 ] && grep -q '^203 C' "$WORK/proto2.fw" &&
  grep -q '^204 K\*' "$WORK/proto2.fw" && grep -q '^202 F0\*' "$WORK/proto2.fw" &&
  grep -q '^212 ERR range' "$WORK/proto2.fw" && grep -q '^206 ERR seq' "$WORK/proto2.fw"; then
  pass "protocol v2: the firmware's $(wc -l <"$WORK/proto2.fw") replies to $(grep -vc '^WAIT' "$WORK/corpus2") lines equal the emulator's (F, C, K, the Q rule, repeats, malformed compact lines)"
else
  fail "protocol v2: the firmware and the emulator answer differently (< firmware, > emulator)" "$WORK/proto2.diff" "$WORK/proto2.fw"
fi
}

# Version 2, STOP with commands queued: the running one ends (X, with the
# steps made), the three behind it are discarded (K), STOPPED gives the
# counters, and the arm moved exactly what X says.
check_stop2() {
start_hil stop2
cat >"$WORK/stop2.in" <<'EOF2'
LINE 40 HELLO 2
WAIT 50
LINE 41 S1Uk@00000
LINE 42 Q1Uk@00000
LINE 43 Q1Uk@00000
LINE 44 Q1Uk@00000
UNTIL 41 BUSY 100 3000
LINE 45 STOP
WAIT 300
EOF2
"$PROBE" "$LINK" <"$WORK/stop2.in" >"$WORK/stop2.probe" 2>&1 || true
stop_hil
made=$(sed -n 's/^41 X[0-9A-F]\([^*]*\)\*.*/\1/p' "$WORK/stop2.probe")
stopped=$(sed -n 's/^45 STOPPED \([-0-9]*\) .*/\1/p' "$WORK/stop2.probe")
moved=$(sed -n 's/^counters //p' "$WORK/stop2.out" | cut -d' ' -f1)
if [ -n "$made" ] && [ -n "$stopped" ] && [ "$stopped" -ge 100 ] && [ "$stopped" -lt 3000 ] &&
  [ "$moved" = "$stopped" ] && [ "$(grep -c '^4[234] K\*' "$WORK/stop2.probe")" = 3 ]; then
  pass "STOP with 3 commands queued: X after $stopped of 3000 steps, K for the 3 queued, STOPPED at the count, the arm moved exactly that"
else
  fail "STOP with commands queued" "$WORK/stop2.probe" "$WORK/stop2.out"
fi
}

# STOP and the emergency stop end a motion at the next motor step.
check_stop() {
start_hil stop
cat >"$WORK/stop.in" <<'EOF'
LINE 40 HELLO 1
WAIT 50
LINE 41 STEP 1 3000 -3000 1500 0 0 0
UNTIL 41 BUSY 100 3000
LINE 42 STOP
WAIT 200
LINE 43 STEP 1 10 0 0 0 0 0
WAIT 400
EOF
"$PROBE" "$LINK" <"$WORK/stop.in" >"$WORK/stop.probe" 2>&1 || true
stop_hil
made=$(sed -n 's/^41 DONE stop [0-9A-F] \(-\?[0-9]*\) .*/\1/p' "$WORK/stop.probe")
stopped=$(sed -n 's/^42 STOPPED \([-0-9]*\) .*/\1/p' "$WORK/stop.probe")
if [ -n "$made" ] && [ "$made" -ge 100 ] && [ "$made" -lt 3000 ] && [ "$stopped" = "$made" ] &&
  grep -q '^43 DONE end 0 10 ' "$WORK/stop.probe" &&
  [ "$(sed -n 's/^counters //p' "$WORK/stop.out" | cut -d' ' -f1)" = $((made + 10)) ]; then
  pass "STOP mid-motion: DONE stop after $made of 3000 steps, STOPPED at the same count, the arm moved exactly that"
else
  fail "STOP mid-motion" "$WORK/stop.probe" "$WORK/stop.out"
fi
}

# The emergency stop: the harness opens the input (SIGUSR1) mid-motion.
check_estop() {
start_hil estop --pace 20
cat >"$WORK/estop.in" <<'EOF'
LINE 40 HELLO 1
WAIT 50
LINE 41 STEP 1 3000 -3000 1500 0 0 0
UNTIL 41 DONE
WAIT 100
LINE 42 STEP 1 10 0 0 0 0 0
WAIT 200
EOF
"$PROBE" "$LINK" <"$WORK/estop.in" >"$WORK/estop.probe" 2>&1 &
probe=$!
wait_for "$WORK/estop.tr" ' < 41 BUSY' || true
kill -USR1 "$HIL_PID" # open the emergency-stop input
wait "$probe" || true
kill -USR1 "$HIL_PID" # close it again
sleep 0.2
printf 'LINE 43 STEP 1 10 0 0 0 0 0\nWAIT 400\n' | "$PROBE" "$LINK" >>"$WORK/estop.probe" 2>&1 || true
stop_hil
made=$(sed -n 's/^41 DONE stop [0-9A-F] \(-\?[0-9]*\) .*/\1/p' "$WORK/estop.probe")
if [ -n "$made" ] && [ "$made" -gt 0 ] && [ "$made" -lt 3000 ] &&
  grep -q '^42 ERR estop the emergency-stop input is open' "$WORK/estop.probe" &&
  grep -q '^43 DONE end 0 10 ' "$WORK/estop.probe"; then
  pass "emergency stop: DONE stop after $made of 3000 steps, STEP refused (ERR estop) while open, accepted once closed"
else
  fail "emergency stop" "$WORK/estop.probe" "$WORK/estop.err"
fi
}

# The emergency stop ends the motion in its own interrupt, at once.
check_estoplat() {
lat=$(sed -n 's/^stop-latency \([0-9]*\) stops: max \([0-9]*\) cycles .*, \([0-9.]*\) step periods, \([0-9]*\) ticks meanwhile$/\1 \2 \3 \4/p' "$WORK/estop.out")
read -r nst lcyc lper lticks <<<"${lat:-0 0 9 9}"
if [ "$nst" -ge 1 ] && [ "$lticks" = 0 ] && awk -v p="$lper" 'BEGIN { exit !(p <= 1.0) }'; then
  pass "emergency stop latency: $lcyc cycles from the input opening to the step timer off ($lper step periods at speed 1), no step between; $(grep '^isr INT0' "$WORK/estop.out")"
else
  fail "emergency stop latency (${lat:-none measured})" "$WORK/estop.out"
fi
}

# A stop that stops: at every speed, six motors stepping, STOP ends the
# motion within one step period of the receive interrupt of its last byte
# (the receive interrupt acts on a STOP with the next number itself), no
# more than one tick is made meanwhile, and DONE stop, STOPPED and the
# arm's counters agree. Speed 60000 is clamped to the top rate (20 µs).
check_lat() {
lat_all=""
lat_bad=""
for v in 1 5 20 60000; do
  start_hil "lat$v" --pace 1
  printf 'LINE 1 HELLO 1\nWAIT 50\nLINE 2 STEP %s 32767 -32767 32767 -32767 32767 -32767\nWAIT 150\nLINE 3 STOP\nUNTIL 3 STOPPED 2000\n' "$v" |
    "$PROBE" "$LINK" >"$WORK/lat$v.probe" 2>&1 || true
  stop_hil
  lat=$(sed -n 's/^stop-latency \([0-9]*\) stops: max \([0-9]*\) cycles .*, \([0-9.]*\) step periods, \([0-9]*\) ticks meanwhile$/\1 \2 \3 \4/p' "$WORK/lat$v.out")
  read -r nst lcyc lper lticks <<<"${lat:-0 0 9 9}"
  made=$(sed -n 's/^2 DONE stop [0-9A-F] \(-\?[0-9]*\) .*/\1/p' "$WORK/lat$v.probe")
  stopped=$(sed -n 's/^3 STOPPED \([-0-9]*\) .*/\1/p' "$WORK/lat$v.probe")
  moved=$(sed -n 's/^counters //p' "$WORK/lat$v.out" | cut -d' ' -f1)
  lat_all="$lat_all speed $v: $lcyc cycles = $lper periods;"
  if ! { [ "$nst" = 1 ] && [ "$lticks" -le 1 ] && awk -v p="$lper" 'BEGIN { exit !(p <= 1.0) }' &&
    [ -n "$made" ] && [ "$made" -gt 0 ] && [ "$made" = "$stopped" ] && [ "$moved" = "$made" ]; }; then
    lat_bad="$lat_bad $v"
  fi
done
if [ -z "$lat_bad" ]; then
  pass "STOP latency at most one step period at every speed:$lat_all DONE stop = STOPPED = the arm's counters"
else
  fail "STOP latency at speeds$lat_bad:$lat_all" "$WORK/lat1.out" "$WORK/lat60000.out" "$WORK/lat60000.probe"
fi
}

# A queued motion that moves nothing and whose condition already holds
# ends C (as the emulator and a direct start answer), also when it was
# prepared behind a running one; resends of several queued lines (by
# number) ask nothing new: the harness's tick check stays exact.
check_proto3() {
cat >"$WORK/corpus3" <<'EOF3'
WAIT 100
LINE 400 HELLO 2
LINE 401 SK\@00000
LINE 402 QK000000 FFFF
WAIT 300
LINE 403 SK000000 FFFF
WAIT 100
LINE 404 SK\@00000
LINE 405 QK\@00000
LINE 406 QK\@00000
LINE 404 SK\@00000
LINE 405 QK\@00000
LINE 406 QK\@00000
WAIT 400
LINE 404 SK\@00000
LINE 405 QK\@00000
LINE 406 QK\@00000
WAIT 100
EOF3
start_hil proto3
"$PROBE" "$LINK" <"$WORK/corpus3" >"$WORK/proto3.fw" 2>&1 || true
stop_hil
"$ARM" board --link "$WORK/emu3.link" --time-scale 0 >"$WORK/emu3.out" 2>"$WORK/emu3.err" &
EMU_PID=$!
wait_for "$WORK/emu3.out" '^link ' || true
"$PROBE" "$WORK/emu3.link" <"$WORK/corpus3" >"$WORK/proto3.emu" 2>&1 || true
kill -INT "$EMU_PID"
wait "$EMU_PID" || true
EMU_PID=
ticks3=$(sed -n 's/^ticks \([0-9]*\) checked against the interpolation, 0 off, 0 unasked$/\1/p' "$WORK/proto3.out")
if grep -q '^402 C0000000\*' "$WORK/proto3.fw" && grep -q '^403 C0000000\*' "$WORK/proto3.fw" &&
  grep -q '^402 C0000000\*' "$WORK/proto3.emu" && [ "$ticks3" = 800 ] &&
  [ "$(sed -n 's/^counters //p' "$WORK/proto3.out" | cut -d' ' -f1)" = 800 ] &&
  [ "$(grep -c '^40[456] F0\*' "$WORK/proto3.fw")" -ge 6 ]; then
  pass "a queued zero-count motion whose condition holds ends C (402 C, as the emulator and a direct start: 403 C); resends of 3 queued lines: $ticks3 ticks checked, 0 off"
else
  fail "zero-count C and resends (ticks: ${ticks3:-?})" "$WORK/proto3.fw" "$WORK/proto3.emu" "$WORK/proto3.out"
fi
}

# The line faster than the firmware reads it: two RANGEs keep the main
# loop busy for about 60 ms (no echo: a 30 ms wait each) while 30 lines
# (450 bytes) arrive at the baud's pace (the harness feeds them whether or
# not the firmware has read the last byte, at real-time pace); the
# 256-byte receive ring fills and the receive interrupt drops what does
# not fit, marking where. The line at the mark is refused (`0 ERR crc bytes
# lost`, even when the cut falls between two lines), and the protocol
# recovers: the host's resend of it is answered.
check_overrun() {
{
  echo 'LINE 500 HELLO 2'
  echo 'WAIT 50'
  echo 'LINE 501 RANGE'
  echo 'LINE 502 RANGE'
  for _ in $(seq 30); do echo 'LINE 503 SENSE'; done
  echo 'WAIT 300'
  echo 'LINE 504 SENSE'
  echo 'WAIT 100'
  echo 'LINE 504 SENSE'
  echo 'WAIT 100'
} >"$WORK/overrun.in"
start_hil overrun --pace 1
"$PROBE" "$LINK" <"$WORK/overrun.in" >"$WORK/overrun.probe" 2>&1 || true
stop_hil
garbled=$(grep -c '^0 ERR crc bytes lost: the line came faster than the board read it\*' "$WORK/overrun.probe" || true)
answered=$(grep -c '^503 SENSE' "$WORK/overrun.probe" || true)
if [ "$garbled" -ge 1 ] && grep -q '^502 RANGE' "$WORK/overrun.probe" && [ "$answered" -ge 1 ] &&
  [ "$answered" -lt 30 ] && grep -q '^504 SENSE' "$WORK/overrun.probe"; then
  pass "line faster than the firmware reads: $((30 - answered)) of 30 lines lost in a full ring, detected ($garbled x 0 ERR crc bytes lost), the resend answered (504 SENSE)"
else
  fail "overrun and recovery ($garbled detected, $answered of 30 answered)" "$WORK/overrun.probe"
fi
}

# HOME on a board without homing switches (docs/protocol.md, "Homing and
# stalls"; every pin of this board is in use): HELLO has no `endstops`
# (absent = 0), a well-formed HOME moves nothing and answers `ERR home
# motor M has no switch` (consuming its number; a repeat gets the same),
# out-of-range numbers `ERR range`, a short line `ERR syntax`, and while a
# motion runs `ERR busy`.
check_homenone() {
cat >"$WORK/home.in" <<'EOF4'
LINE 600 HELLO 2
WAIT 50
LINE 601 HOME 2 -1 400 100 50 2000 -1125
WAIT 50
LINE 601 HOME 2 -1 400 100 50 2000 -1125
WAIT 50
LINE 602 HOME 7 -1 400 100 50 2000 0
WAIT 50
LINE 603 HOME 2 -1 400
WAIT 50
LINE 604 SK\@00000
LINE 605 HOME 1 1 400 100 50 2000 0
WAIT 300
LINE 605 HOME 1 1 400 100 50 2000 0
WAIT 50
EOF4
start_hil home
"$PROBE" "$LINK" <"$WORK/home.in" >"$WORK/home.probe" 2>&1 || true
stop_hil
if grep -q '^600 HELLO 2 ' "$WORK/home.probe" && ! grep -q 'endstops=' "$WORK/home.probe" &&
  [ "$(grep -c '^601 ERR home motor 2 has no switch\*' "$WORK/home.probe")" = 2 ] &&
  grep -q '^602 ERR range ' "$WORK/home.probe" && grep -q '^603 ERR syntax' "$WORK/home.probe" &&
  grep -q '^605 ERR busy' "$WORK/home.probe" && grep -q '^605 ERR home motor 1 has no switch' "$WORK/home.probe" &&
  [ "$(sed -n 's/^counters //p' "$WORK/home.out")" = "200 0 0 0 0 0" ]; then
  pass "HOME without switches: HELLO without endstops, ERR home motor N has no switch (repeatable), ERR range, ERR syntax, ERR busy while moving; nothing moved but the one motion"
else
  fail "HOME without switches" "$WORK/home.probe" "$WORK/home.out"
fi
}

# Homing on a build with switches (ENDSTOPS=0x07: M1…M3 on the chain at
# ADC6; docs/firmware.md, "Homing"): the harness presses M1's switch at
# counter -300 and below, M2's at -500 and below, M3's at 400 and above.
# From five random start poses (raw STEP), raw HOME lines home each motor
# in turn (moving it off its switch before the next: the switches share one
# input); each cycle ends HOMED with the motor's counter = at, and the
# harness's counters (where the motors really are) are the switch points
# exactly: the slow seek stopped at the step where the switch closed.
check_homing() {
RANDOM=25
home_bad=""
home_seen=""
for k in 1 2 3 4 5; do
  r1=$((RANDOM % 1000 - 200)) r2=$((RANDOM % 1000 - 400)) r3=$((RANDOM % 900 - 600))
  LINK=$WORK/homing$k.link
  "$HIL" --firmware "$WORK/home.elf" --link "$LINK" --switches 1:-300:-1,2:-500:-1,3:400:1 \
    >"$WORK/homing$k.out" 2>"$WORK/homing$k.err" &
  HIL_PID=$!
  wait_for "$WORK/homing$k.out" '^link ' || true
  printf 'LINE 1 HELLO 1\nWAIT 50\nLINE 2 STEP 20 %s %s %s 0 0 0\nUNTIL 2 DONE\nLINE 3 HOME 1 -1 1000 200 50 3000 0\nUNTIL 3 HOMED\nLINE 4 STEP 20 100 0 0 0 0 0\nUNTIL 4 DONE\nLINE 5 HOME 2 -1 1000 200 50 3000 -1125\nUNTIL 5 HOMED\nLINE 6 STEP 20 0 100 0 0 0 0\nUNTIL 6 DONE\nLINE 7 HOME 3 1 1000 200 50 3000 1200\nUNTIL 7 HOMED\nLINE 8 HELLO 1\nWAIT 50\n' \
    "$r1" "$r2" "$r3" | "$PROBE" "$LINK" >"$WORK/homing$k.probe" 2>&1 || true
  stop_hil
  c=$(sed -n 's/^counters //p' "$WORK/homing$k.out")
  home_seen="$home_seen ($r1 $r2 $r3)"
  if ! { grep -q "^3 HOMED 1 0 $r2 $r3 0 0 0\*" "$WORK/homing$k.probe" &&
    grep -q "^5 HOMED 2 100 -1125 $r3 0 0 0\*" "$WORK/homing$k.probe" &&
    grep -q '^7 HOMED 3 100 -1025 1200 0 0 0\*' "$WORK/homing$k.probe" &&
    grep -q '^8 HELLO 1 .* endstops=07 homed=07 ' "$WORK/homing$k.probe" &&
    [ "$c" = "-200 -400 400 0 0 0" ]; }; then
    home_bad="$home_bad $k"
  fi
done
if [ -z "$home_bad" ]; then
  pass "homing from 5 random starts (M1 M2 M3 at$home_seen): each HOME ends HOMED at its switch step exactly (the arm at -300, -500, 400 when each homed), HELLO endstops=07 homed=07"
else
  fail "homing from random starts (runs$home_bad)" "$WORK/homing${home_bad##* }.probe" "$WORK/homing${home_bad##* }.out"
fi
}

# The cycle's errors and STOP: no switch within max, STOP mid-seek (the
# HOME's number ends like a motion's, DONE stop; the motor is not homed).
check_homerr() {
LINK=$WORK/homerr.link
"$HIL" --firmware "$WORK/home.elf" --link "$LINK" --switches 1:-300:-1,2:-500:-1,3:400:1 \
  >"$WORK/homerr.out" 2>"$WORK/homerr.err" &
HIL_PID=$!
wait_for "$WORK/homerr.out" '^link ' || true
printf 'LINE 1 HELLO 1\nWAIT 50\nLINE 2 HOME 1 -1 1000 200 50 100 0\nUNTIL 2 ERR\nLINE 3 HOME 1 -1 100 100 50 3000 0\nUNTIL 3 BUSY 100\nLINE 4 STOP\nUNTIL 4 STOPPED\nLINE 5 HOME 4 1 100 100 50 3000 0\nWAIT 50\nLINE 6 HELLO 1\nWAIT 50\n' |
  "$PROBE" "$LINK" >"$WORK/homerr.probe" 2>&1 || true
stop_hil
if grep -q '^2 ERR home no switch after 100 steps\*' "$WORK/homerr.probe" &&
  grep -q '^3 DONE stop 0 -[0-9]* 0 0 0 0 0\*' "$WORK/homerr.probe" && grep -q '^4 STOPPED ' "$WORK/homerr.probe" &&
  grep -q '^5 ERR home motor 4 has no switch' "$WORK/homerr.probe" && grep -q '^6 HELLO 1 .* homed=00 ' "$WORK/homerr.probe"; then
  pass "homing errors: ERR home no switch after 100 steps, STOP mid-seek (DONE stop, STOPPED, not homed), ERR home motor 4 has no switch"
else
  fail "homing errors" "$WORK/homerr.probe"
fi
}

# End-to-end homing through the host, on a build with a switch on every
# motor (ENDSTOPS=0x3F; the harness presses each where firmware/board.toml's
# [[endstops]] say, so counter 0 is the true home): from five random start
# poses the firmware does not know, `arm home` finds every switch, `arm
# where` then says counters 0 0 0 0 0 0 (the board's own HELLO too), and
# the search and grasp after it equals the simulator's (the harness's
# counters, where the arm really is, included).
check_home6() {
SW6=2:2150:1,3:600:1,4:2750:1,5:-2750:-1,6:50:1,1:-3050:-1
RANDOM=250
for k in 1 2 3 4 5; do
  # Before each switch: below the "max" ones, above the "min" ones.
  st="$((RANDOM % 600 - 300)),$((RANDOM % 600 - 300)),$((RANDOM % 500 - 300)),$((RANDOM % 600 - 300)),$((RANDOM % 600 - 300)),$((-(RANDOM % 300)))"
  HIL_ELF=$WORK/home6.elf HILARGS="--switches $SW6 --start $st" PREP=home PROFILE=$FW/board.toml \
    grasp "home-$k" >"$WORK/home-$k.grasp"
  board_pos=$(grep ' < [0-9]* HELLO ' "$WORK/home-$k.tr" | tail -n +2 | head -1 | sed -n 's/.* pos=\([-0-9,]*\).*/\1/p')
  if grep -q '^ok ' "$WORK/home-$k.grasp" && grep -q 'stands at home: M2, M3, M4, M5, M6, M1 homed' "$WORK/home-$k.home" &&
    grep -q '^counters 0 0 0 0 0 0$' "$WORK/home-$k.where" && [ "$board_pos" = "0,0,0,0,0,0" ]; then
    pass "arm home from ($st): arm where counters 0 0 0 0 0 0 = the board's, $(grep -c ' > [0-9]* HOME ' "$WORK/home-$k.tr") HOME cycles; $(sed 's/^ok     //' "$WORK/home-$k.grasp")"
  else
    cat "$WORK/home-$k.grasp"
    fail "arm home from ($st) (board pos ${board_pos:-?})" "$WORK/home-$k.home" "$WORK/home-$k.where" "$WORK/home-$k.err"
  fi
done
}

# A stall (docs/protocol.md, "Homing and stalls"): the harness stalls the
# gripper (M6) after 200 steps of one motion: its steps move nothing and its
# driver's DIAG line, on the switch chain, goes high. The firmware ends the
# motion at once (`T… stalled: position unknown`, the queue behind it K);
# the host stops ("stalled: position unknown; home first", exit 70); the
# next run says "home first" (the board's HELLO: homed=00) before moving; a
# raw STEP gets `ERR unhomed`; after `arm home` a run moves again.
check_stall() {
printf 'grip width=30\n' >"$WORK/stall.arm"
printf 'joints waist=1\n' >"$WORK/stall-short.arm"
HIL_ELF=$WORK/home6.elf start_hil stall --switches "$SW6" --profile "$FW/board.toml" --stall 6:200
"$ARM" home --port "$LINK" --profile "$FW/board.toml" >"$WORK/stall.home" 2>&1 || true
sc1=0 sc2=0 sc3=0
"$ARM" run "$WORK/stall.arm" --port "$LINK" --profile "$FW/board.toml" >"$WORK/stall.run1" 2>&1 || sc1=$?
"$ARM" run "$WORK/stall-short.arm" --port "$LINK" --profile "$FW/board.toml" >"$WORK/stall.run2" 2>&1 || sc2=$?
printf 'LINE 900 HELLO 2\nWAIT 50\nLINE 901 STEP 10 5 0 0 0 0 0\nWAIT 50\nLINE 902 SK\\@00000\nWAIT 50\n' |
  "$PROBE" "$LINK" >"$WORK/stall.probe" 2>&1 || true
"$ARM" home --port "$LINK" --profile "$FW/board.toml" >"$WORK/stall.home2" 2>&1 || true
"$ARM" run "$WORK/stall-short.arm" --port "$LINK" --profile "$FW/board.toml" >"$WORK/stall.run3" 2>&1 || sc3=$?
stop_hil
if [ "$sc1" = 70 ] && grep -q 'stalled: position unknown; home first (`arm home --port' "$WORK/stall.run1" &&
  grep -Eq ' < [0-9]+ T[0-9A-F][^ ]* stalled: position unknown\*' "$WORK/stall.tr" &&
  grep -q 'motor 6 stalls' "$WORK/stall.err" && [ "$sc2" = 70 ] && grep -q 'home first' "$WORK/stall.run2" &&
  grep -q '^900 HELLO 2 .* endstops=3F homed=00 ' "$WORK/stall.probe" &&
  grep -q '^901 ERR unhomed position unknown: home first\*' "$WORK/stall.probe" &&
  grep -q '^902 ERR unhomed position unknown: home first\*' "$WORK/stall.probe" &&
  grep -q 'stands at home' "$WORK/stall.home2" && [ "$sc3" = 0 ]; then
  pass "stall: the firmware ends the motion (T… stalled: position unknown, $(grep -c ' < [0-9]* K\*' "$WORK/stall.tr") queued K), the host says stalled: position unknown; home first (exit 70), then home first before moving; STEP and S refused ERR unhomed (homed=00); after arm home a run moves"
else
  fail "stall (exits $sc1 $sc2 $sc3)" "$WORK/stall.run1" "$WORK/stall.run2" "$WORK/stall.probe" "$WORK/stall.err"
fi
}

# A receive overrun in the USART itself (DOR0): the harness feeds bytes at
# the baud's pace whether or not the firmware has read the last one, through
# the USART's two-byte FIFO and shift register (docs/firmware.md, "Hardware
# in the loop"). The shipped firmware always reads within a byte time, so a
# build whose step interrupt starves everything else (MIN_OCR1A=28, allowed
# only with STARVE_OK) runs six motors at the top rate while a line comes:
# frames are lost, the first read after the motion sees DOR0, the firmware
# refuses the line (`0 ERR crc bytes lost`) and answers the host's resend.
check_dor() {
HIL_ELF=$WORK/starve.elf start_hil dor --pace 1
printf 'LINE 1 HELLO 2\nWAIT 50\nLINE 2 STEP 60000 32767 -32767 32767 -32767 32767 -32767\nWAIT 100\nLINE 3 SENSE\nUNTIL 2 DONE\nWAIT 100\nLINE 3 SENSE\nWAIT 100\n' |
  "$PROBE" "$LINK" >"$WORK/dor.probe" 2>&1 || true
stop_hil
lostf=$(sed -n 's/^overruns \([0-9]*\) .*/\1/p' "$WORK/dor.out")
if [ "${lostf:-0}" -ge 1 ] && grep -q '^0 ERR crc bytes lost: the line came faster than the board read it\*' "$WORK/dor.probe" &&
  grep -q '^2 DONE end ' "$WORK/dor.probe" && grep -q '^3 SENSE 0\*' "$WORK/dor.probe"; then
  pass "a receive overrun (DOR0): $lostf frames lost while the step interrupt starved the receiver, detected (0 ERR crc bytes lost), the resend answered (3 SENSE)"
else
  fail "receive overrun (${lostf:-?} frames lost)" "$WORK/dor.probe" "$WORK/dor.out"
fi
}

# A build whose step rate would starve the main loop does not compile.
check_assert() {
if avr-gcc -mmcu=atmega328p -DF_CPU=16000000UL -DMIN_OCR1A=37 -Os -std=gnu11 -c motion.c -o "$WORK/starve.o" 2>"$WORK/starve.err"; then
  fail "MIN_OCR1A=37 compiled: the static assertion on the step interrupt's share is missing" "$WORK/starve.err"
elif grep -q 'starve the main loop' "$WORK/starve.err" &&
  avr-gcc -mmcu=atmega328p -DF_CPU=16000000UL -DMIN_OCR1A=38 -Os -std=gnu11 -c motion.c -o "$WORK/starve.o"; then
  pass "MIN_OCR1A=37 fails to compile (the step interrupt would take over 85 % of the CPU), 38 compiles"
else
  fail "the starvation assertion" "$WORK/starve.err"
fi
}

# Flashing: the avrdude line `make flash` runs (no board here: make -n).
check_flash() {
flashline=$(make -s -n flash PORT=/dev/ttyACM0 | grep avrdude || true)
if [ "$flashline" = "avrdude -p m328p -c arduino -P /dev/ttyACM0 -b 115200 -D -U flash:w:build/armscript.hex:i" ]; then
  pass "make flash PORT=/dev/ttyACM0 runs: $flashline"
else
  fail "make flash: ${flashline:-no avrdude line}" /dev/null
fi
}

# The emergency stop through the host: the run ends, cancelled.
check_estophost() {
printf 'speed 1\njoints waist=60\n' >"$WORK/slow.arm"
start_hil estop-host --pace 20
"$ARM" zero --port "$LINK" >/dev/null
code=0
"$ARM" run "$WORK/slow.arm" --port "$LINK" >"$WORK/estop-host.run" 2>&1 &
host=$!
wait_for "$WORK/estop-host.tr" ' BUSY' || true
kill -USR1 "$HIL_PID"
wait "$host" || code=$?
kill -USR1 "$HIL_PID"
stop_hil
if [ "$code" = 70 ] && grep -q 'cancelled' "$WORK/estop-host.run" && grep -Eq ' < [0-9]* (DONE stop|X[0-9A-F])' "$WORK/estop-host.tr"; then
  pass "emergency stop under arm run: DONE stop, the run ends cancelled (exit 70)"
else
  fail "emergency stop under arm run (exit $code)" "$WORK/estop-host.run"
fi
}

# A reset mid-run: the host notices (exit 74), later runs refuse to move
# (A016) until `arm zero`.
check_reset() {
start_hil reset --pace 20
"$ARM" zero --port "$LINK" >/dev/null
code1=0
"$ARM" run "$WORK/slow.arm" --port "$LINK" >"$WORK/reset.run1" 2>&1 &
host=$!
wait_for "$WORK/reset.tr" ' BUSY' || true
kill -USR2 "$HIL_PID" # the reset button
wait "$host" || code1=$?
code2=0
"$ARM" run "$WORK/slow.arm" --port "$LINK" >"$WORK/reset.run2" 2>&1 || code2=$?
"$ARM" zero --port "$LINK" >"$WORK/reset.zero" 2>&1
printf 'joints waist=1\n' >"$WORK/short.arm"
code3=0
"$ARM" run "$WORK/short.arm" --port "$LINK" >"$WORK/reset.run3" 2>&1 || code3=$?
stop_hil
boots=$(grep -c ' < 0 BOOT ' "$WORK/reset.tr" || true)
if [ "$code1" = 74 ] && grep -q 'reset' "$WORK/reset.run1" && [ "$code2" = 70 ] &&
  grep -q 'A016' "$WORK/reset.run2" && grep -q 'arm zero' "$WORK/reset.run2" && [ "$code3" = 0 ] &&
  [ "$boots" = 2 ]; then
  pass "reset mid-run: the host stops (exit 74, reset), the next run refuses (A016) until arm zero, then moves"
else
  fail "reset mid-run (exits $code1 $code2 $code3, $boots BOOT lines)" "$WORK/reset.run1" "$WORK/reset.run2" "$WORK/reset.run3"
fi
}

# A reset with commands queued: a slow line (speed 1) streams its
# increments, the reset button is pressed while some wait on the board; the
# host stops (exit 74), the next run refuses (A016) until `arm zero`.
check_reset2() {
printf 'speed 1\nhmove dx=-5 count=20\n' >"$WORK/line.arm"
start_hil reset2 --pace 5
"$ARM" zero --port "$LINK" >/dev/null
code1=0
"$ARM" run "$WORK/line.arm" --port "$LINK" >"$WORK/reset2.run1" 2>&1 &
host=$!
wait_for "$WORK/reset2.tr" ' > [0-9]* Q' || true
sleep 0.2
queued=$(awk '/ > [0-9]+ Q/ { q++ } / < [0-9]+ [FCXK]/ { q-- } END { print q + 0 }' "$WORK/reset2.tr")
kill -USR2 "$HIL_PID"
wait "$host" || code1=$?
code2=0
"$ARM" run "$WORK/short.arm" --port "$LINK" >"$WORK/reset2.run2" 2>&1 || code2=$?
stop_hil
if [ "$code1" = 74 ] && grep -q 'reset' "$WORK/reset2.run1" && [ "$code2" = 70 ] &&
  grep -q 'A016' "$WORK/reset2.run2" && [ "$queued" -ge 1 ]; then
  pass "reset with $queued commands queued: the host stops (exit 74), the next run refuses (A016) until arm zero"
else
  fail "reset with commands queued (exits $code1 $code2, $queued queued)" "$WORK/reset2.run1" "$WORK/reset2.run2"
fi
}

# A guarded stop with commands queued, and the gap between queued motions,
# at real-time pace (the host's latency is then what a real board sees):
# the grasp over v2 equals the simulator command for command (as above),
# the guarded lines' stops discard queued commands (K), and no queued
# command's first step comes more than one step period after the last step
# of the one before.
check_pace() {
start_hil pace --pace 1
"$ARM" zero --port "$LINK" >/dev/null
code=0
"$ARM" run "$GRASP" --port "$LINK" --trace "$WORK/pace.board.csv" >/dev/null 2>"$WORK/pace.err" || code=$?
stop_hil
"$ARM" run "$GRASP" --trace "$WORK/pace.sim.csv" >/dev/null 2>&1 || true
gapline=$(grep '^gaps ' "$WORK/pace.out" || true)
periods=$(echo "$gapline" | sed -n 's/.* \([0-9.]*\) step periods$/\1/p')
skips=$(grep -c ' < [0-9]* K\*' "$WORK/pace.tr" || true)
if [ "$code" = 0 ] && same_steps "$WORK/pace.board.csv" "$WORK/pace.sim.csv" && [ "$skips" -ge 1 ] &&
  [ -n "$periods" ] && awk -v p="$periods" 'BEGIN { exit !(p <= 1.0) }'; then
  pass "v2 at real-time pace: the grasp's trace equals the simulator's, $skips queued commands discarded at guarded stops, $gapline"
else
  fail "v2 at real-time pace (exit $code, $skips K, $gapline)" "$WORK/pace.err" "$WORK/pace.out"
fi

# The drivers' timing over the whole grasp (docs/firmware.md, "Wiring"):
# STEP high and low at least 1.9 µs (DRV8825; A4988: 1 µs), DIR set-up
# before a STEP edge at least 650 ns (DRV8825; A4988: 200 ns).
pl=$(sed -n 's/^pulses STEP high min \([0-9]*\) cycles .*, low min \([0-9]*\) .*, DIR set-up min \([0-9]*\) .*/\1 \2 \3/p' "$WORK/pace.out")
read -r phigh plow psetup <<<"${pl:-0 0 0}"
if [ "$phigh" -ge 31 ] && [ "$plow" -ge 31 ] && [ "$psetup" -ge 11 ]; then
  pass "driver timing in the grasp: STEP high >= $phigh cycles, low >= $plow, DIR set-up >= $psetup (DRV8825 needs 31, 31, 11)"
else
  fail "driver timing (${pl:-not measured})" "$WORK/pace.out"
fi
isrs=$(sed -n 's/^isr \([A-Z0-9_]*\).*: max \([0-9]*\) cycles.*/\1 \2/p' "$WORK/pace.out" | tr '\n' ',')
echo "info   interrupts' worst cases over the grasp at real-time pace (cycles): $isrs"
}

# Consecutive unguarded motions across statements, at real-time pace: the
# host sends a statement's commands while the one before still runs (it
# waits only before what observes the arm), so no statement's first step
# comes more than one step period after the last step of the one before;
# the trace equals the simulator's. In version 2 (one motion a command, as
# the analysis below counts them); version 3's commands of several
# increments are the grasps' above.
check_chain() {
printf 'turn -30\njoints shoulder=41 elbow=111.32\nhmove z=-10 dx=5 count=4\nhmove dx=-5 count=4\nspeed 20\nturn -20\nturn -30\njoints shoulder=45\nhome\n' >"$WORK/chain.arm"
start_hil chain --pace 1
"$ARM" zero --port "$LINK" >/dev/null
code=0
"$ARM" run "$WORK/chain.arm" --port "$LINK" --protocol 2 --trace "$WORK/chain.board.csv" >/dev/null 2>"$WORK/chain.run" || code=$?
stop_hil
"$ARM" run "$WORK/chain.arm" --trace "$WORK/chain.sim.csv" >/dev/null 2>&1 || true
# A gap is across statements when the trace rows (one per motion, in the
# order of the motions' first sends) of the two motions have other lines.
across=$(python3 - "$WORK/chain.tr" "$WORK/chain.board.csv" "$WORK/chain.err" <<'PY'
import re, sys
tr, csv, err = sys.argv[1:4]
gaps = {int(m.group(1)): float(m.group(2))
        for m in re.finditer(r'gap before (\d+): \d+ cycles \(([0-9.]+) step periods\)', open(err).read())}
rows = [l.split(',') for l in open(csv).read().split('\n')[1:] if l]
seqs = []
for l in open(tr):
    cyc, d, seq, body = l.rstrip('\n').split(' ', 3)
    word = body.split(' ')[0].split('*')[0]
    if d == '>' and word[:1] in 'SQ' and len(word) > 1 and word not in ('SENSE', 'STOP') and int(seq) not in seqs:
        seqs.append(int(seq))
b = [gaps.get(s) for k, s in enumerate(seqs) if k and rows[k][0] != rows[k - 1][0]]
ok = len(seqs) == len(rows) and b and None not in b
print(f"{len(b)} {max(b) if ok else 99:.3f}" if ok else f"0 99 (motions {len(seqs)}, rows {len(rows)}, gaps {b})")
PY
)
read -r nacross pacross _ <<<"$across"
if [ "$code" = 0 ] && same_steps "$WORK/chain.board.csv" "$WORK/chain.sim.csv" && [ "$nacross" -ge 6 ] &&
  awk -v p="$pacross" 'BEGIN { exit !(p <= 1.0) }'; then
  pass "v2 across statements: $nacross gaps between consecutive unguarded statements' steps, max $pacross step periods; the trace equals the simulator's"
else
  fail "v2 across statements (exit $code, $across)" "$WORK/chain.run" "$WORK/chain.err"
fi
}

# run_group NAME CHECK…: the checks one after another in a subshell of their
# own (its own harness and emulator, state folder and counts), in the
# background; what it prints in $WORK/NAME.log, its counts and time in
# $WORK/NAME.count.
run_group() {
  local name=$1
  shift
  (
    HIL_PID= EMU_PID=
    trap stop_procs EXIT
    export XDG_STATE_HOME=$WORK/state-$name
    passed=0 failed=0
    local t0 c
    t0=$(date +%s)
    for c in "$@"; do
      "check_$c"
    done
    echo "$passed $failed $(($(date +%s) - t0))" >"$WORK/$name.count"
  ) >"$WORK/$name.log" 2>&1 &
  GROUP_PIDS+=($!)
}

# 20 generated worlds: boxes and cylinders at varied bearings, distances and
# sizes (deterministic, so a failure reproduces).
for i in $(seq 0 19); do
  dir=$(((i * 37) % 81 - 40))
  dist=$((262 + (i * 23) % 110))
  height=$((90 + (i * 13) % 90))
  platform=$(((i * 11) % 50))
  {
    echo "temperature_c = $((20 + i % 15)).0"
    echo "[[object]]"
    echo "name = \"thing $i\""
    if [ $((i % 2)) = 0 ]; then
      echo 'shape = "box"'
      echo "width_mm = $((40 + (i * 7) % 25))"
      echo "depth_mm = $((40 + (i * 5) % 30))"
    else
      echo 'shape = "cylinder"'
      echo "diameter_mm = $((40 + (i * 7) % 25))"
    fi
    echo "direction_deg = $dir"
    echo "distance_mm = $dist"
    echo "height_mm = $height"
    echo "platform_mm = $platform"
  } >"$WORK/gen-$i.toml"
done

# The grasps bound to the simulator, half to a core; the probes and the
# checks at real-time pace (their harness waits for the wall clock) beside.
run_group a worlds v1 genb
run_group b genr det homing homerr home6 stall
run_group c proto proto2 stop2 stop estop estoplat lat proto3 overrun homenone dor assert flash estophost reset reset2 pace chain
wait "${GROUP_PIDS[@]}" || true
for g in a b c; do
  cat "$WORK/$g.log"
  if [ -f "$WORK/$g.count" ]; then
    read -r p f s <"$WORK/$g.count"
    passed=$((passed + p))
    failed=$((failed + f))
    echo "info   group $g: $p passed, $f failed in $s s"
  else
    failed=$((failed + 1))
    echo "FAILED group $g stopped before its end (the log above)"
  fi
done

echo "firmware tests took $(($(date +%s) - built)) s after $((built - started)) s of building"
echo "$passed passed, $failed failed"
[ "$failed" = 0 ]
