#!/bin/sh
# make -C firmware-avr bench: cycle-accurate figures from simavr plus the kernel's accuracy.
# Last line: bearing_cycles=N rotating_cycles=N corrected_cycles=N float_cycles=N naive_cycles=N max_err_deg=E flash_bytes=N
#            ram_bytes=N adc_bound_hz=F achieved_hz=F
set -eu
BUILD=${BUILD:-build}
PY=${PY:-../.venv/bin/python}
F_CPU=16000000
ADC_PRESCALER=128
ADC_CLOCKS=13
SETS_CONVERSIONS=32 # 8 channels x 4 samples (src/sampling.h)

marks=$(timeout 120 "$BUILD/bench_runner" "$BUILD/bench/kernel_cycles.elf")
mark() { echo "$marks" | awk -v m="mark=$1" -v k="$2" '$1 == m { for (i = 2; i <= NF; i++) { split($i, kv, "="); if (kv[1] == k) print kv[2] } }'; }
fixed=$(mark 1 mean_cycles); fixed_max=$(mark 1 max_cycles)
rot=$(mark 5 mean_cycles); rot_max=$(mark 5 max_cycles)
corr=$(mark 6 mean_cycles); corr_max=$(mark 6 max_cycles)
flt=$(mark 2 mean_cycles); flt_max=$(mark 2 max_cycles)
naive=$(mark 3 mean_cycles); naive_max=$(mark 3 max_cycles)

rate=$(timeout 120 "$BUILD/virtual_board" "$BUILD/mona.elf" --measure-rate 2 2>/dev/null)
achieved=$(echo "$rate" | sed -n 's/.*achieved_hz=\([0-9.]*\).*/\1/p')
bound=$(awk -v f=$F_CPU -v p=$ADC_PRESCALER -v c=$ADC_CLOCKS -v n=$SETS_CONVERSIONS \
    'BEGIN { printf "%.2f", f / p / c / n }')

acc=$(timeout 300 "$PY" -m theodolite.dev.ckernel --vectors 100000)
max_err=$(echo "$acc" | tail -1 | sed -n 's/.*max_err_deg=\([0-9.]*\).*/\1/p')

sizes=$(avr-size -A "$BUILD/mona.elf")
sec() { echo "$sizes" | awk -v s="$1" '$1 == s { print $2 }'; }
flash=$(($(sec .text) + $(sec .data)))
ram=$(($(sec .data) + $(sec .bss)))

awk -v fx="$fixed" -v fxm="$fixed_max" -v ro="$rot" -v rom="$rot_max" -v fl="$flt" \
    -v flm="$flt_max" -v na="$naive" -v nam="$naive_max" -v co="$corr" -v com="$corr_max" 'BEGIN {
    printf "%-34s %10s %10s %9s %9s\n", "bearing from 8 intensities", "mean_cyc", "max_cyc", "mean_us", "vs_naive"
    printf "%-34s %10.1f %10d %9.2f %8.1fx\n", "fixed point, front window", fx, fxm, fx / 16, na / fx
    printf "%-34s %10.1f %10d %9.2f %8.1fx\n", "fixed point, rotating window", ro, rom, ro / 16, na / ro
    printf "%-34s %10.1f %10d %9.2f %8.1fx\n", "front + range + correction", co, com, co / 16, na / co
    printf "%-34s %10.1f\n", "  of which range + correction", co - fx
    printf "%-34s %10.1f %10d %9.2f %8.1fx\n", "float, precomputed trig + atan2f", fl, flm, fl / 16, na / fl
    printf "%-34s %10.1f %10d %9.2f %8.1fx\n", "float, sinf/cosf per bearing", na, nam, na / 16, 1
}'
echo
echo "accuracy against float64 (Eq. 3 with the stored weights):"
echo "$acc" | sed '$d'
echo
echo "sampling: $rate"
echo "ADC-bound rate: $F_CPU Hz / $ADC_PRESCALER / $ADC_CLOCKS clocks / $SETS_CONVERSIONS conversions per set = $bound Hz"
echo "firmware: flash $flash bytes of 12288, static RAM $ram bytes of 1024"
echo
printf "bearing_cycles=%.0f rotating_cycles=%.0f corrected_cycles=%.0f float_cycles=%.0f naive_cycles=%.0f max_err_deg=%s flash_bytes=%d ram_bytes=%d adc_bound_hz=%s achieved_hz=%s\n" \
    "$fixed" "$rot" "$corr" "$flt" "$naive" "$max_err" "$flash" "$ram" "$bound" "$achieved"
