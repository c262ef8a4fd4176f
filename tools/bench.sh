#!/usr/bin/env bash
# make bench: wall time (median of 7 runs of 20000 steps), steps per second on one core (the
# bench is single-threaded: 1e9 / ns per step), instructions per step (callgrind, counting only
# bench_run), mean Newton iterations and state size for each model and build (double, float,
# fixed point); then the replay tool's throughput in samples per second (whole tool: parse, step,
# print) and its instructions per sample. Instruction counts are the stable figures; wall time
# moves with the machine's load. A benchmark: prints, never fails on speed.
set -euo pipefail
host=${1:-build/host}
steps=20000
printf '%-8s %-7s %12s %12s %14s %12s %12s\n' model real ns/step steps/s instr/step newton_iter state_bytes
for real in f64 f32 q; do
    bin="$host/sins_bench_$real"
    for model in linear static dynamic; do
        line=$("$bin" "$model" "$steps" 7)
        ns=$(sed -E 's/.*ns_per_step_median=([0-9.]+).*/\1/' <<<"$line")
        bytes=$(sed -E 's/.*state_bytes=([0-9]+).*/\1/' <<<"$line")
        iters=$(sed -E 's/.*newton_iter_mean=([0-9.]+).*/\1/' <<<"$line")
        name=$(sed -E 's/.*real=([a-z]+).*/\1/' <<<"$line")
        out=$(mktemp)
        valgrind --tool=callgrind --callgrind-out-file="$out" --toggle-collect=bench_run \
            "$bin" "$model" "$steps" 1 >/dev/null 2>&1
        ir=$(grep -E '^(summary|totals):' "$out" | head -1 | awk '{print $2}')
        rm -f "$out"
        printf "%-8s %-7s %12s %12s %14s %12s %12s\n" "$model" "$name" "$ns" \
            "$(awk -v a="$ns" 'BEGIN { printf "%.0f", 1e9 / a }')" \
            "$(awk -v a="$ir" -v b="$steps" 'BEGIN { printf "%.0f", a / b }')" "$iters" "$bytes"
    done
done

# Replay throughput: a 60 s, 1 kHz angles file (the bench's tumbling maneuver as the instruments
# show it), each tool and model, median wall of 3 runs; instructions per sample from callgrind
# on the first 10 s (the whole process: start-up, parsing, the core and the output).
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
gen() {
    awk -v n="$1" 'BEGIN {
        print "t,beta_x,beta_y,beta_z,phi_x,phi_y,phi_z"
        for (k = 0; k < n; ++k) {
            t = k / 1000.0
            w0 = 0.8 * sin(1.3 * t); w1 = 0.6 * cos(0.9 * t); w2 = 0.5 * sin(2.1 * t + 0.4)
            f0 = 1.5 * sin(0.7 * t); f1 = 9.8 + 2.0 * cos(1.1 * t); f2 = 1.2 * sin(1.9 * t)
            # instrument i reads its angle about axis (i + 2) % 3 (tools/bench/sins_bench.c)
            printf "%.6f,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", t,
                -0.237 * w1 / 2.8, -0.237 * w2 / 2.8, -0.237 * w0 / 2.8,
                -0.036 * f1 / 1.56, -0.036 * f2 / 1.56, -0.036 * f0 / 1.56
        }
    }'
}
gen 60001 >"$work/long.csv"
gen 10001 >"$work/short.csv"
printf '\n%-16s %-8s %8s %10s %12s %14s\n' replay model samples wall_s samples/s instr/sample
for tool in sins_replay sins_replay_f32 sins_replay_q; do
    for model in linear static dynamic; do
        walls=()
        for _ in 1 2 3; do
            t0=$(date +%s.%N)
            "$host/$tool" --model "$model" --rate 1000 "$work/long.csv" /dev/null
            t1=$(date +%s.%N)
            walls+=("$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.4f", b - a }')")
        done
        wall=$(printf '%s\n' "${walls[@]}" | sort -n | sed -n 2p)
        out="$work/cg.out"
        valgrind --tool=callgrind --callgrind-out-file="$out" \
            "$host/$tool" --model "$model" --rate 1000 "$work/short.csv" /dev/null >/dev/null 2>&1
        ir=$(grep -E '^(summary|totals):' "$out" | head -1 | awk '{print $2}')
        printf '%-16s %-8s %8s %10s %12s %14s\n' "$tool" "$model" 60001 "$wall" \
            "$(awk -v a="$wall" 'BEGIN { printf "%.0f", 60001 / a }')" \
            "$(awk -v a="$ir" 'BEGIN { printf "%.0f", a / 10001 }')"
    done
done
