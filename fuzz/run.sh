#!/usr/bin/env bash
# Builds every fuzz target and runs each for a bounded time on its seed corpus, then prints
# target | executions | crashes | wall time. Exits non-zero when any target crashed (panic,
# abort, timeout or out-of-memory: libFuzzer leaves the input in fuzz/artifacts/<target>/).
#   fuzz/run.sh [SECONDS_PER_TARGET] [--runs N] [--dev] [--record]
# SECONDS_PER_TARGET defaults to 7 (CI: about a minute for the 8 targets); --runs N stops a
# target earlier, once it has executed N inputs. --dev builds without optimisation: a few
# times quicker to build from clean, several times slower to run (what CI uses: it builds
# from clean and runs briefly). --record also writes fuzz/last-run.json and the table in
# fuzz/README.md (the documented long run); --render-readme only re-renders that table from
# fuzz/last-run.json.
# Needs the nightly toolchain and cargo-fuzz; honours CARGO_TARGET_DIR.
set -euo pipefail
fuzz="$(cd "$(dirname "$0")" && pwd)"
seconds=7
runs=-1
record=false
render_only=false
profile=release
usage() { echo "usage: fuzz/run.sh [SECONDS_PER_TARGET] [--runs N] [--dev] [--record]" >&2; exit 2; }
while (($#)); do
    case "$1" in
        --record) record=true ;;
        --dev) profile=debug ;;
        --render-readme) render_only=true ;;
        --runs) [[ "${2:-}" =~ ^[0-9]+$ ]] || usage; runs="$2"; shift ;;
        *[!0-9]* | '') usage ;;
        *) seconds="$1" ;;
    esac
    shift
done
targets=(cdr bag_mcap bag_metadata msg_parser params ros_args policy_weights dpl_weights)

# fuzz/README.md's "Last long run" section, rendered from fuzz/last-run.json.
render_readme() {
    local json="$fuzz/last-run.json" out="$scratch/README.md" table="$scratch/table.md"
    field() { sed -n "s/^  \"$1\": \"\{0,1\}\([^\",]*\)\"\{0,1\},\{0,1\}$/\1/p" "$json"; }
    local date commit seconds runs machine profile invocation
    date="$(field date)" commit="$(field commit)" seconds="$(field seconds_per_target)"
    runs="$(field runs_per_target)" profile="$(field profile)"
    machine="$(sed -n 's/^  "machine": "\(.*\)",$/\1/p' "$json")"
    invocation="fuzz/run.sh $seconds"
    [[ "$runs" != -1 ]] && invocation+=" --runs $runs"
    [[ "$profile" == debug ]] && invocation+=" --dev"
    {
        echo "<!-- last-run:begin (written by fuzz/run.sh --record from last-run.json; do not edit) -->"
        echo "Run of $date at commit \`$commit\`, \`$invocation --record\`, on $machine:"
        echo
        echo "| target | executions | crashes | wall time [s] |"
        echo "| --- | ---: | ---: | ---: |"
        sed -n 's/^ *{ "target": "\([^"]*\)", "executions": \([0-9]*\), "crashes": \([0-9]*\), "wall_s": \([0-9]*\) },\{0,1\}$/| `\1` | \2 | \3 | \4 |/p' "$json"
        echo "<!-- last-run:end -->"
    } > "$table"
    awk -v table="$table" '
        /<!-- last-run:begin/ { while ((getline line < table) > 0) print line; skip = 1; next }
        /<!-- last-run:end/ { skip = 0; next }
        !skip { print }
    ' "$fuzz/README.md" > "$out"
    cp "$out" "$fuzz/README.md"
}

if $render_only; then
    scratch="$(mktemp -d)"
    trap 'rm -rf "$scratch"' EXIT
    render_readme
    exit 0
fi

# The commit the targets are built from (not the one checked out when a long run ends).
commit="$(git -C "$fuzz" rev-parse --short HEAD 2>/dev/null || echo unknown)"
git -C "$fuzz/.." diff --quiet HEAD 2>/dev/null || commit+="+changes"
"$fuzz/seed-corpora.sh" > /dev/null
cd "$fuzz"
# No sanitizer: the code under test is safe Rust, where ASan finds little, and without it
# the build is quicker and the runs execute about twice as many inputs. Debug assertions and
# overflow checks stay on (cargo fuzz's default), so an overflow is a crash too.
build_start=$SECONDS
dev=()
[[ $profile == debug ]] && dev=(--dev)
cargo +nightly fuzz build --sanitizer none "${dev[@]}"
build_s=$((SECONDS - build_start))
bin_dir="${CARGO_TARGET_DIR:-$fuzz/target}/x86_64-unknown-linux-gnu/$profile"

scratch="$(mktemp -d)"
# The targets write each input to a file here: on a tmpfs when there is one.
io="$(mktemp -d -p "$( [[ -d /dev/shm ]] && echo /dev/shm || echo "${TMPDIR:-/tmp}")")"
trap 'rm -rf "$scratch" "$io"' EXIT
export SOCIALDRIVE_FUZZ_SCRATCH="$io"
# What libFuzzer leaves for a failure (not its `slow-unit-*` notes).
found() { find "$1" -type f \( -name 'crash-*' -o -name 'timeout-*' -o -name 'oom-*' -o -name 'leak-*' \) | wc -l; }
# A hang: 10 s for an input, 60 s unoptimised (the golden bag takes ~10 s there).
timeout=10
[[ $profile == debug ]] && timeout=60
rows=()
failed=0
printf '%-16s %14s %8s %8s\n' target executions crashes wall_s
for t in "${targets[@]}"; do
    mkdir -p "artifacts/$t"
    before=$(found "artifacts/$t")
    log="$scratch/$t.log"
    start=$SECONDS
    # -rss_limit_mb: 2 GiB is out of memory.
    rc=0
    "$bin_dir/$t" "corpus/$t" -max_total_time="$seconds" -runs="$runs" -timeout="$timeout" -rss_limit_mb=2048 \
        -print_final_stats=1 -artifact_prefix="artifacts/$t/" > "$log" 2>&1 || rc=$?
    wall=$((SECONDS - start))
    execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
    crashes=$(( $(found "artifacts/$t") - before ))
    if ((rc != 0 && crashes == 0)); then crashes=1; fi
    if ((crashes > 0)); then
        failed=1
        echo "--- $t: exit $rc; last lines of its log:" >&2
        tail -30 "$log" >&2
    fi
    printf '%-16s %14s %8d %8d\n' "$t" "${execs:-?}" "$crashes" "$wall"
    rows+=("$t ${execs:-0} $crashes $wall")
done
echo "fuzz targets built in ${build_s} s"

if $record; then
    cpu="$(sed -n 's/^model name\s*: //p' /proc/cpuinfo | head -1)"
    machine="$(nproc) cores ($cpu), $(uname -sm), shared with other work, so timings are noisy"
    date="$(date -u +%Y-%m-%dT%H:%M:%SZ)"
    {
        printf '{\n  "date": "%s",\n  "commit": "%s",\n  "seconds_per_target": %d,\n  "runs_per_target": %d,\n' \
            "$date" "$commit" "$seconds" "$runs"
        printf '  "profile": "%s",\n  "machine": "%s",\n  "targets": [\n' "$profile" "$machine"
        for i in "${!rows[@]}"; do
            read -r t e c w <<< "${rows[$i]}"
            sep=","; ((i == ${#rows[@]} - 1)) && sep=""
            printf '    { "target": "%s", "executions": %s, "crashes": %s, "wall_s": %s }%s\n' "$t" "$e" "$c" "$w" "$sep"
        done
        printf '  ]\n}\n'
    } > last-run.json
    render_readme
fi
exit "$failed"
