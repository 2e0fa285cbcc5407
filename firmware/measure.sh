#!/usr/bin/env bash
# firmware/measure.sh: the step timing docs/firmware.md reports, measured on
# simavr with arm-hil: the interval between M1's step edges at each speed
# setting with all six motors stepping, then the shortest step period the
# interrupt sustains (firmware rebuilt with a lower MIN_OCR1A into a scratch
# directory). Run firmware/test.sh first (it builds the harness).
set -euo pipefail
cd "$(dirname "$0")"
HIL=hil/target/release/arm-hil
PROBE=hil/target/release/hil-probe
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT

# interval ELF SPEED STEPS: "min max" cycles between M1's edges, and the
# step ISR's worst case.
interval() {
  "$HIL" --firmware "$1" --link "$W/link" >"$W/out" 2>"$W/err" &
  local pid=$!
  for _ in $(seq 100); do grep -q '^link' "$W/out" && break; sleep 0.05; done
  printf 'LINE 1 HELLO 1\nWAIT 50\nLINE 2 STEP %s %s %s %s %s %s %s\nUNTIL 2 DONE\n' \
    "$2" "$3" "-$3" "$3" "-$3" "$3" "-$3" | "$PROBE" "$W/link" >"$W/probe"
  kill -INT $pid
  wait $pid || true
  local iv isr done mean
  iv=$(sed -n 's/^step-interval M1 min \([0-9]*\) max \([0-9]*\) cycles/\1 \2/p' "$W/out")
  mean=$(sed -n 's/^step-edges M1 .*(mean \([0-9.]*\))/\1/p' "$W/out")
  isr=$(sed -n 's/^isr TIMER1_COMPA (step): max \([0-9]*\) cycles.*/\1/p' "$W/out")
  done=$(grep -o 'DONE [a-z]* [0-9A-F] [-0-9]*' "$W/probe" | head -1)
  echo "$iv mean=$mean isr=$isr $done"
}

echo "speed  steps/s  M1 interval min..max (cycles, µs)"
for v in 1 2 5 10 15 20; do
  read -r lo hi rest <<<"$(interval build/armscript.elf $v $((v * 100)))"
  printf '%5d  %7d  %d..%d (%.2f..%.2f µs)  %s\n' $v $((v * 100)) "$lo" "$hi" \
    "$(echo "$lo / 16" | bc -l)" "$(echo "$hi / 16" | bc -l)" "$rest"
done
read -r lo hi rest <<<"$(interval build/armscript.elf 60000 20000)"
echo "fastest (speed >= 500, OCR1A 39): $lo..$hi cycles $rest"

echo "OCR1A  period(cycles)  M1 interval min..max, mean (the ISR keeps up while the mean is the period)"
for ocr in 29 24 20 17 15 13; do
  mkdir -p "$W/fw$ocr"
  make -s -B EXTRA_CFLAGS="-DMIN_OCR1A=$ocr" build/armscript.elf >/dev/null
  cp build/armscript.elf "$W/fw$ocr/armscript.elf"
  read -r lo hi rest <<<"$(interval "$W/fw$ocr/armscript.elf" 60000 20000)"
  printf '%5d  %6d  %d..%d  %s\n' $ocr $(((ocr + 1) * 8)) "$lo" "$hi" "$rest"
done
make -s -B build/armscript.elf >/dev/null
