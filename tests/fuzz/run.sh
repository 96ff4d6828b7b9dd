#!/usr/bin/env bash
# Builds the core's libFuzzer targets (clang, ASan + UBSan, RSSR_FUZZ=ON) and runs each for a
# bounded time, RSSR_FUZZ_JOBS (default 2) at a time, in RSSR_FUZZ_BUILD (default build/fuzz):
#     tests/fuzz/run.sh [SECONDS_EACH] [TARGET...]      (default 30 s, every fuzz_*.c)
#     tests/fuzz/run.sh 3600                            (the long run: an hour per target)
# Seeds come from the golden vectors (make_seeds.py); the corpus each run finds is kept in
# build/fuzz/corpus/<target>, so a long run resumes where the last one stopped. A crash, a
# sanitizer report, a leak, a timeout (10 s per input) or an out-of-memory input is a finding:
# it is written to build/fuzz/findings/<target>/ and the script fails. Replay one with
#     build/fuzz/tests/fuzz/<target> build/fuzz/findings/<target>/crash-...
# The log also carries each finding's input in base64, for a machine whose files are gone.
# The last line per target gives its executions; build/fuzz/summary.txt collects them.
# Deterministic mode, for CI: RSSR_FUZZ_RUNS="fuzz_joint=500000 fuzz_pose=..." gives each target
# a fixed number of executions from the fixed seed RSSR_FUZZ_SEED (default 1) instead of a time,
# so a run does not depend on the machine's load. It is not bit-reproducible across machines
# (glibc picks CPU-specific sin/cos/atan2 that round differently, and libFuzzer mutates with
# compared values that include addresses): CI's machine found a finding that seed 1 did not find
# here (docs/guarantees.md, defect 13). Before fuzzing, each
# target replays the inputs of its past findings, tests/fuzz/findings/<target>-*: a fixed
# finding stays fixed.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
seconds=${1:-30}
shift || true
build=${RSSR_FUZZ_BUILD:-build/fuzz}
CC=clang cmake -S . -B "$build" -DRSSR_FUZZ=ON -DRSSR_BUILD_TESTS=OFF \
    -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build "$build" -j "$(nproc)" >/dev/null
if [ "$#" -gt 0 ]; then
    targets=("$@")
else
    mapfile -t targets < <(for source in tests/fuzz/fuzz_*.c; do basename "$source" .c; done)
fi
python3 tests/fuzz/make_seeds.py "$build/seeds"
: > "$build/summary.txt"

run_target() {
    local target=$1 log="$build/logs/$1.log"
    mkdir -p "$build/corpus/$target" "$build/findings/$target" "$build/seeds/$target" "$build/logs"
    local status=0 budget=(-max_total_time="$seconds") runs_wanted past
    for past in tests/fuzz/findings/"$target"-*; do
        [ -e "$past" ] || continue
        if ! "$build/tests/fuzz/$target" "$past" >"$log" 2>&1; then
            echo "$target: FINDING again: $past" | tee -a "$build/summary.txt"
            tail -n 20 "$log" >&2
            return 1
        fi
    done
    runs_wanted=$(tr ' ' '\n' <<<"${RSSR_FUZZ_RUNS:-}" | sed -n "s/^$target=//p")
    if [ -n "$runs_wanted" ]; then
        budget=(-runs="$runs_wanted" -seed="${RSSR_FUZZ_SEED:-1}")
    fi
    ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1 \
        "$build/tests/fuzz/$target" "${budget[@]}" -max_len=1024 -timeout=10 \
        -rss_limit_mb=2048 -dict=tests/fuzz/fuzz.dict -print_final_stats=1 \
        -artifact_prefix="$build/findings/$target/" \
        "$build/corpus/$target" "$build/seeds/$target" >"$log" 2>&1 || status=$?
    local runs corpus
    runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -n 1)
    corpus=$(find "$build/corpus/$target" -type f | wc -l)
    if [ "$status" -eq 0 ]; then
        echo "$target: ${runs:-?} executions (${runs_wanted:+seed ${RSSR_FUZZ_SEED:-1}, }${runs_wanted:-${seconds} s}), corpus $corpus inputs, no finding" \
            | tee -a "$build/summary.txt"
    else
        echo "$target: FINDING after ${runs:-?} executions (exit $status):" | tee -a "$build/summary.txt"
        grep -m 3 -E 'invariant violated|runtime error|ERROR: |SUMMARY' "$log" >&2 || tail -n 20 "$log" >&2
        # the input itself, so that a finding of a CI run can be replayed from its log alone:
        #     base64 -d > finding <<< '...'; build/fuzz/tests/fuzz/<target> finding
        local finding
        for finding in "$build/findings/$target"/*; do
            [ -f "$finding" ] && echo "$(basename "$finding") (base64): $(base64 -w 0 "$finding")" >&2
        done
    fi
    return "$status"
}

failed=0
pids=()
for target in "${targets[@]}"; do
    run_target "$target" &
    pids+=($!)
    if [ "${#pids[@]}" -ge "${RSSR_FUZZ_JOBS:-2}" ]; then
        wait "${pids[0]}" || failed=1
        pids=("${pids[@]:1}")
    fi
done
for pid in "${pids[@]}"; do wait "$pid" || failed=1; done
exit "$failed"
