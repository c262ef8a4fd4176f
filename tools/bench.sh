#!/usr/bin/env bash
# make bench: wall time (median of 7 runs of 20000 steps) and instructions per step (callgrind,
# counting only bench_run), mean Newton iterations and state size for each model and real type. A benchmark: prints, never fails on speed.
set -euo pipefail
host=${1:-build/host}
steps=20000
printf '%-8s %-7s %12s %14s %12s %12s\n' model real ns/step instr/step newton_iter state_bytes
for real in f64 f32; do
    bin="$host/sins_bench_$real"
    for model in linear static dynamic; do
        line=$("$bin" "$model" "$steps" 7)
        ns=$(sed -E 's/.*ns_per_step_median=([0-9.]+).*/\1/' <<<"$line")
        bytes=$(sed -E 's/.*state_bytes=([0-9]+).*/\1/' <<<"$line")
        iters=$(sed -E 's/.*newton_iter_mean=([0-9.]+).*/\1/' <<<"$line")
        out=$(mktemp)
        valgrind --tool=callgrind --callgrind-out-file="$out" --toggle-collect=bench_run \
            "$bin" "$model" "$steps" 1 >/dev/null 2>&1
        ir=$(grep -E '^(summary|totals):' "$out" | head -1 | awk '{print $2}')
        rm -f "$out"
        printf "%-8s %-7s %12s %14s %12s %12s\n" "$model" "$real" "$ns" \
            "$(awk -v a="$ir" -v b="$steps" 'BEGIN { printf "%.0f", a / b }')" "$iters" "$bytes"
    done
done
