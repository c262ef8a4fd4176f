#!/usr/bin/env bash
# lanes.sh - runs make stages in lanes side by side (`make test`): each lane runs its stages one
# after another, every lane at once, each stage's output in LOGDIR/STAGE.log. A failed stage
# does not stop the others. At the end: each stage's result and wall time, the tail of every
# failed stage's log; exit status 1 if any failed.
#
#   [LANES_FIRST="STAGE ..."] .ci/lanes.sh LOGDIR "STAGE STAGE ..." ["STAGE ..." ...]
#
# LANES_FIRST: stages run one after another before the lanes (lane 0: what they all need, such
# as the venv and the host build); if one fails the lanes do not start.
# The first lane runs at the caller's priority, the others at nice +LANES_NICE (default 10): the
# first is the real-time HIL lane (the CAN VM), whose sample clock must win the CPU when the
# host stages want both cores. Host stages run with make -jLANES_JOBS (default 2).
set -u
[ $# -ge 2 ] || { echo "usage: $0 LOGDIR 'STAGE ...' ['STAGE ...' ...]" >&2; exit 2; }
logdir=$1
shift
mkdir -p "$logdir"
rm -f "$logdir"/*.log "$logdir"/*.result
make_cmd=${MAKE:-make}

run_lane() {  # lane number, its stages
    local lane=$1 stage t0 t1 rc prio="" fail=0
    [ "$lane" -gt 1 ] && prio="nice -n ${LANES_NICE:-10}"
    for stage in $2; do
        t0=$EPOCHREALTIME
        # a fresh make per stage: the caller's jobserver (MAKEFLAGS) does not reach this script
        env -u MAKEFLAGS -u MFLAGS -u MAKELEVEL $prio "$make_cmd" --no-print-directory \
            -j"${LANES_JOBS:-2}" "$stage" >"$logdir/$stage.log" 2>&1
        rc=$?
        t1=$EPOCHREALTIME
        printf '%s %s %s %s %s\n' "$lane" "$stage" "$rc" "$t0" "$t1" >"$logdir/$stage.result"
        printf 'lanes: [lane %s] %-12s %s after %.0f s\n' "$lane" "$stage" \
            "$([ "$rc" = 0 ] && echo ok || echo "FAILED (exit $rc)")" \
            "$(awk -v a="$t0" -v b="$t1" 'BEGIN { print b - a }')"
        [ "$rc" = 0 ] || fail=1
    done
    return $fail
}

start=$EPOCHREALTIME
first=${LANES_FIRST:-}
if [ -n "$first" ]; then
    echo "lanes: first: $first"
    run_lane 0 "$first" || { echo "lanes: a first stage failed: the lanes do not start" >&2; }
fi
n=0
pids=()
for lane in "$@"; do
    [ -n "$first" ] && [ -n "$(cat "$logdir"/*.result 2>/dev/null | awk '$3 != 0')" ] && break
    n=$((n + 1))
    echo "lanes: lane $n: $lane"
    run_lane "$n" "$lane" &
    pids+=($!)
done
for p in "${pids[@]}"; do
    wait "$p"
done
end=$EPOCHREALTIME

failed=()
echo
echo "stage times (wall; lanes side by side):"
printf '  %-4s %-12s %-8s %8s\n' lane stage result "s"
for lane in "$first" "$@"; do
    for stage in $lane; do
        if [ -f "$logdir/$stage.result" ]; then
            read -r l _ rc t0 t1 <"$logdir/$stage.result"
            printf '  %-4s %-12s %-8s %8.1f\n' "$l" "$stage" "$([ "$rc" = 0 ] && echo ok || echo FAILED)" \
                "$(awk -v a="$t0" -v b="$t1" 'BEGIN { print b - a }')"
            [ "$rc" = 0 ] || failed+=("$stage")
        else
            printf '  %-4s %-12s %-8s\n' - "$stage" "not run"
            failed+=("$stage")
        fi
    done
done
printf '  total (lanes): %.1f s\n' "$(awk -v a="$start" -v b="$end" 'BEGIN { print b - a }')"
for stage in "${failed[@]}"; do
    echo
    echo "---- $stage FAILED: the end of $logdir/$stage.log ----"
    tail -n 40 "$logdir/$stage.log"
done
[ ${#failed[@]} -eq 0 ]
