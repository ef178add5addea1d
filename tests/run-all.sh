#!/usr/bin/env bash
# Every test of the workspace, with the interop peers they need.
#
# The interop tests talk to independent implementations of ROS 2's formats: the Python
# packages rosbags and mcap-ros2-support (bags) and Eclipse Cyclone DDS (DDS). They live in a
# virtual environment under target/ (made once, refreshed when a requirements file changes);
# the tests find it through SOCIALDRIVE_PYTHON. DDS tests put themselves into loopback-only
# network namespaces (they need root, `unshare` and `ip`). Extra arguments go to cargo test.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"

venv="$root/target/py-venv"
requirements=()
for f in bags/tests/python/requirements.txt nodes/ros/tests/python/requirements.txt; do
    [[ -f "$f" ]] && requirements+=("$f")
done
if ((${#requirements[@]})); then
    stamp="$(cat "${requirements[@]}" | sha256sum | cut -c1-16)"
    if [[ ! -x "$venv/bin/python" || "$(cat "$venv/.stamp" 2>/dev/null)" != "$stamp" ]]; then
        echo "setting up the Python interop peers in $venv" >&2
        rm -rf "$venv"
        python3 -m venv "$venv"
        "$venv/bin/pip" install --quiet --disable-pip-version-check $(printf -- '-r %s ' "${requirements[@]}")
        echo "$stamp" > "$venv/.stamp"
    fi
    export SOCIALDRIVE_PYTHON="$venv/bin/python"
fi

cargo test --workspace "$@"
