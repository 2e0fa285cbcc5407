#!/usr/bin/env bash
# firmware/measure.sh: the step timing docs/firmware.md reports, measured on
# simavr with arm-hil: the interval between M1's step edges at each speed
# setting with all six motors stepping, then the shortest step period the
# interrupt sustains (firmware rebuilt with a lower MIN_OCR1A into a scratch
# directory). `measure.sh link` measures only the line: a straight line's
# increments with protocol 1 and 2 at speeds 10 and 20, at real-time pace
# (bytes per increment each way, the gap between increments, how long the
# line took against the motors' own time); `measure.sh wire` the same for
# protocol 2 and 3 at 0.5 mm increments (arm-hil --fine-pace; HILARGS=
# for the old pacing). Run firmware/test.sh first (it
# builds the harness, in the main target/); HIL_TARGET=DIR if it was built
# elsewhere (../target/debug with HIL_PROFILE=debug); ARM=path for `arm`.
set -euo pipefail
cd "$(dirname "$0")"
HIL_TARGET=${HIL_TARGET:-../target/release}
HIL=$HIL_TARGET/arm-hil
PROBE=$HIL_TARGET/hil-probe
ARM=${ARM:-../target/release/arm}
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT

# link PROTOCOL SPEED: Figure 7's line there and back (20 increments of
# about 30 ticks) on the firmware at real-time pace.
link() {
  export XDG_STATE_HOME=$W/state
  rm -f "$W/out" "$W/link" # the child truncates it only once it has started
  "$HIL" --firmware build/armscript.elf --link "$W/link" --transcript "$W/tr" --pace 1 >"$W/out" 2>"$W/err" &
  local pid=$!
  for _ in $(seq 100); do grep -q '^link' "$W/out" && break; sleep 0.05; done
  printf 'turn -30\njoints shoulder=41 elbow=111.32\nspeed %s\nhmove z=-10 dx=5 count=10\nhmove dx=-5 count=10\n' "$2" >"$W/line.arm"
  "$ARM" zero --port "$W/link" >/dev/null
  "$ARM" run "$W/line.arm" --port "$W/link" --protocol "$1" --trace "$W/line.csv" >/dev/null
  kill -INT $pid
  wait $pid || true
  # The 20 increments: the lines after the first two motions (the turn, the joints).
  python3 - "$W/tr" "$W/line.csv" "$1" "$2" "$W/err" <<'PY'
import re, sys
tr, csv, proto, speed, err = sys.argv[1:6]
gaps = {int(m.group(1)): (int(m.group(2)), float(m.group(3)))
        for m in re.finditer(r'gap before (\d+): (\d+) cycles \(([0-9.]+) step periods\)', open(err).read())}
rows = [l.split(',') for l in open(csv).read().split('\n')[1:] if l]
ticks = [max(abs(int(x)) for x in r[2:8]) for r in rows][2:]
lines = [l.rstrip('\n').split(' ', 3) for l in open(tr)]
motions = 0
out = inn = 0
t0 = t1 = None
seqs = []
for cyc, d, seq, body in lines:
    word = body.split(' ')[0].split('*')[0]
    is_motion = d == '>' and (word in ('STEP', 'GRIP') or (word[:1] in 'SQ' and len(word) > 1 and word not in ('SENSE', 'STOP')))
    if is_motion and int(seq) not in seqs:
        motions += 1
        seqs.append(int(seq))
    # The line starts when the motion before it ends (its reply): version
    # 2 sends the line's first increments while that one still runs.
    if len(seqs) >= 2 and d == '<' and int(seq) == seqs[1] and not body.startswith('BUSY'):
        t0 = int(cyc)
    if motions <= 2 or int(seq) < seqs[2]:
        continue
    n = len(seq) + len(body) + 3
    if d == '>':
        out += n
    elif not body.startswith('BUSY'):
        inn += n
        t1 = int(cyc)
incs = len(ticks)
rate = 100 * int(speed)
motor_s = sum(ticks) / rate
took = (t1 - t0) / 16e6
# Within each line: the gaps before its 2nd … 10th increment.
within = [gaps[s] for k, s in enumerate(seqs[2:22]) if k % 10 and s in gaps]
cyc, per = max(within) if within else (0, 0.0)
bound = [gaps[s] for k, s in enumerate(seqs[2:22]) if k % 10 == 0 and s in gaps]
print(f"v{proto} speed {speed}: {incs} increments of {min(ticks)}..{max(ticks)} ticks; "
      f"{out / incs:.1f} bytes/increment to the board, {inn / incs:.1f} back; "
      f"line {took * 1000:.0f} ms for {motor_s * 1000:.0f} ms of motor time ({took / motor_s:.2f}x); "
      f"longest gap between a line's increments {cyc / 16:.0f} us = {per:.3f} step periods "
      f"(at the statements' starts: {', '.join(f'{p:.3f}' for _, p in bound)} periods)")
PY
}

if [ "${1:-}" = link ]; then
  for p in 1 2; do for v in 10 20; do link $p $v; done; done
  exit 0
fi

# wire PROTOCOL: Figure 7's line in 0.5 mm increments (190 of 1 … 5 ticks)
# at speed 20, at real-time pace (issue 26, item 5): the line's time from
# the end of the motion before it to its last reply, over the motors' own
# time; bytes per increment each way (heartbeats apart).
wire() {
  export XDG_STATE_HOME=$W/state
  rm -f "$W/out" "$W/link"
  # shellcheck disable=SC2086
  "$HIL" --firmware build/armscript.elf --link "$W/link" --transcript "$W/tr" --pace 1 ${HILARGS---fine-pace} >"$W/out" 2>"$W/err" &
  local pid=$!
  for _ in $(seq 100); do grep -q '^link' "$W/out" && break; sleep 0.05; done
  printf 'turn -30\njoints shoulder=41 elbow=111.32\nspeed 20\nhmove z=-10 dx=0.5 count=190\n' >"$W/wire.arm"
  "$ARM" zero --port "$W/link" >/dev/null
  "$ARM" run "$W/wire.arm" --port "$W/link" --protocol "$1" --trace "$W/wire.csv" >/dev/null
  kill -INT $pid
  wait $pid || true
  python3 - "$W/tr" "$W/wire.csv" "$1" <<'PY'
import sys
tr, csv, proto = sys.argv[1:4]
rows = [l.split(',') for l in open(csv).read().split('\n')[1:] if l]
ticks = [max(abs(int(x)) for x in r[2:8]) for r in rows if r[0] == '4']
lines = [l.rstrip('\n').split(' ', 3) for l in open(tr)]
seqs, out, inn, t0, t1, heart = [], 0, 0, None, None, 0
for cyc, d, seq, body in lines:
    word = body.split(' ')[0].split('*')[0]
    if d == '>' and word[:1] in 'SQ' and word not in ('SENSE', 'STOP') and int(seq) not in seqs:
        seqs.append(int(seq))
    n = len(seq) + len(body) + 3
    # The line starts when the joints' motion ends: its reply began then.
    if len(seqs) >= 2 and d == '<' and int(seq) == seqs[1] and not body.startswith('BUSY'):
        t0 = int(cyc) - n * 10 / 115200 * 16e6
    if len(seqs) < 3 or int(seq) < seqs[2]:
        continue
    if d == '>':
        out += n
    elif body.startswith('BUSY'):
        heart += n
    else:
        inn += n
        t1 = int(cyc)
incs = len(ticks)
motor_s = sum(ticks) / 2000
took = (t1 - t0) / 16e6
print(f"v{proto}: {incs} increments of {min(ticks)}..{max(ticks)} ticks in {len(seqs) - 2} commands; "
      f"{out / incs:.1f} bytes/increment to the board, {inn / incs:.1f} back (+{heart / incs:.1f} of heartbeats); "
      f"line {took * 1000:.1f} ms for {motor_s * 1000:.1f} ms of motor time ({took / motor_s:.3f}x)")
PY
}

if [ "${1:-}" = wire ]; then
  for p in 2 3 2 3; do wire $p; done
  exit 0
fi

# interval ELF SPEED STEPS: "min max" cycles between M1's edges, and the
# step ISR's worst case.
interval() {
  rm -f "$W/out"
  "$HIL" --firmware "$1" --link "$W/link" >"$W/out" 2>"$W/err" &
  local pid=$!
  for _ in $(seq 100); do grep -q '^link' "$W/out" && break; sleep 0.05; done
  printf 'LINE 1 HELLO 1\nWAIT 50\nLINE 2 STEP %s %s %s %s %s %s %s\nUNTIL 2 DONE\n' \
    "$2" "$3" "-$3" "$3" "-$3" "$3" "-$3" | "$PROBE" "$W/link" >"$W/probe"
  local beats
  beats=$(grep -c '^2 BUSY' "$W/probe" || true)
  kill -INT $pid
  wait $pid || true
  local iv isr done mean
  iv=$(sed -n 's/^step-interval M1 min \([0-9]*\) max \([0-9]*\) cycles/\1 \2/p' "$W/out")
  mean=$(sed -n 's/^step-edges M1 .*(mean \([0-9.]*\))/\1/p' "$W/out")
  isr=$(sed -n 's/^isr TIMER1_COMPA (step): max \([0-9]*\) cycles.*/\1/p' "$W/out")
  done=$(grep -o 'DONE [a-z]* [0-9A-F] [-0-9]*' "$W/probe" | head -1)
  echo "$iv mean=$mean isr=$isr busy=$beats $done"
}

echo "speed  steps/s  M1 interval min..max (cycles, µs)"
for v in 1 2 5 10 15 20; do
  read -r lo hi rest <<<"$(interval build/armscript.elf $v $((v * 100)))"
  printf '%5d  %7d  %d..%d (%.2f..%.2f µs)  %s\n' $v $((v * 100)) "$lo" "$hi" \
    "$(echo "$lo / 16" | bc -l)" "$(echo "$hi / 16" | bc -l)" "$rest"
done
read -r lo hi rest <<<"$(interval build/armscript.elf 60000 20000)"
echo "fastest (speed >= 500, OCR1A 39): $lo..$hi cycles $rest"

# Below MIN_OCR1A 38 the build fails (the static assertion in motion.c);
# STARVE_OK builds past it for this measurement: heartbeats (BUSY) and the
# STOP reply show whether the main loop is still served.
echo "OCR1A  period(cycles)  M1 interval min..max, mean (the ISR keeps up while the mean is the period)"
for ocr in 37 33 31 30 29 24; do
  make -s BUILD="$W/fw$ocr" EXTRA_CFLAGS="-DMIN_OCR1A=$ocr -DSTARVE_OK" "$W/fw$ocr/armscript.elf" >/dev/null
  read -r lo hi rest <<<"$(interval "$W/fw$ocr/armscript.elf" 60000 20000)"
  printf '%5d  %6d  %d..%d  %s\n' $ocr $(((ocr + 1) * 8)) "$lo" "$hi" "$rest"
done
