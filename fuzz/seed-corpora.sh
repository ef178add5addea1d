#!/usr/bin/env bash
# Builds the seed corpora fuzz/corpus/<target>/ from the committed small seeds (fuzz/seeds/)
# and the repository's own files: the golden bags, the shipped configs and launch file, the
# .msg files and the shipped weights. Existing corpus entries (what earlier runs found) stay.
#   fuzz/seed-corpora.sh               build the corpora
#   fuzz/seed-corpora.sh --regenerate  first rewrite fuzz/seeds/ with the project's writers
#                                      (fuzz/seed-gen.rs; the formats changed, or a new type)
set -euo pipefail
fuzz="$(cd "$(dirname "$0")" && pwd)"
repo="$(dirname "$fuzz")"
corpus="$fuzz/corpus"

if [[ "${1:-}" == "--regenerate" ]]; then
    for t in cdr bag_mcap bag_metadata policy_weights dpl_weights; do rm -rf "${fuzz:?}/seeds/$t"; done
    (cd "$fuzz" && cargo +nightly fuzz build --sanitizer none seed-gen)
    SEED_GEN_OUT="$fuzz/seeds" "${CARGO_TARGET_DIR:-$fuzz/target}/x86_64-unknown-linux-gnu/release/seed-gen"
fi

targets=(cdr bag_mcap bag_metadata msg_parser params ros_args policy_weights dpl_weights)
for t in "${targets[@]}"; do
    mkdir -p "$corpus/$t"
    if [[ -d "$fuzz/seeds/$t" ]]; then cp "$fuzz/seeds/$t"/* "$corpus/$t/"; fi
done

# Bags: the golden MCAP files; their metadata.yaml as is (it names a file the target does not
# have) and pointed at the target's own small bag file.
for bag in "$repo"/bags/golden/*/; do
    name="$(basename "$bag")"
    for mcap in "$bag"*.mcap; do cp "$mcap" "$corpus/bag_mcap/golden-$name.mcap"; done
    cp "$bag/metadata.yaml" "$corpus/bag_metadata/golden-$name.yaml"
    sed 's/[^ ]*\.mcap$/tiny_0.mcap/' "$bag/metadata.yaml" > "$corpus/bag_metadata/golden-$name-tiny.yaml"
done

# The .msg files, ours and the standard ones.
for msg in "$repo"/msgs/msg/*.msg "$repo"/msgs/std_interfaces/*/msg/*.msg; do
    pkg="$(basename "$(dirname "$(dirname "$msg")")")"
    cp "$msg" "$corpus/msg_parser/$pkg-$(basename "$msg")"
done

# Params files: every shipped config.
for yaml in "$repo"/config/*.yaml; do cp "$yaml" "$corpus/params/config-$(basename "$yaml")"; done

# `--ros-args` lines: each command of the shipped launch file, its words `\0`-separated.
n=0
for launch in "$repo"/config/launch/*.xml; do
    while IFS= read -r cmd; do
        n=$((n + 1))
        printf '%s' "$cmd" | tr -s ' ' '\0' > "$corpus/ros_args/launch-$n"
    done < <(grep -o 'cmd="[^"]*"' "$launch" | sed -e 's/^cmd="//' -e 's/"$//')
done

# Weights: the shipped policies; the shipped DPL weights as sidecar, `\0`, weights.
for policy in "$repo"/models/policy/*/policy.safetensors; do
    cp "$policy" "$corpus/policy_weights/shipped-$(basename "$(dirname "$policy")")"
done
{ cat "$repo/models/dpl/dpl.safetensors.json"; printf '\0'; cat "$repo/models/dpl/dpl.safetensors"; } \
    > "$corpus/dpl_weights/shipped-dpl"

for t in "${targets[@]}"; do printf '%-16s %4d seeds\n' "$t" "$(find "$corpus/$t" -type f | wc -l)"; done
