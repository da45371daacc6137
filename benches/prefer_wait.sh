#!/usr/bin/env bash
# A cold `POST /v1/gaits` with `Prefer: wait=10` (issue #12): for each case
# and round, a fresh `gaitd serve` on an empty database, one request, the
# wall time until its answer (200: the orbit; 202: not ready within 10 s).
#
#   benches/prefer_wait.sh                 # this tree
#   OLD=14d46ff benches/prefer_wait.sh     # and a commit before, side by side
#
# OLD builds that commit in a git worktree under /tmp with its own target
# dir. ROUNDS (default 5) rounds per case, alternating old and new.
set -euo pipefail
cd "$(dirname "$0")/.."
root="$(pwd)"
rounds="${ROUNDS:-5}"

cargo build --release --bin gaitd >&2
binaries=("new=$root/target/release/gaitd")
if [ -n "${OLD:-}" ]; then
    old_tree="/tmp/gaitd-bench-old-$OLD"
    [ -d "$old_tree" ] || git worktree add --detach "$old_tree" "$OLD" >&2
    (cd "$old_tree" && cargo build --release --bin gaitd --target-dir /tmp/gaitd-bench-old-target >&2)
    binaries=("old=/tmp/gaitd-bench-old-target/release/gaitd" "${binaries[@]}")
fi

cases=(
    'reference BG 5|{"gait": "BG", "speed": 5.0}'
    'reference HG 5|{"gait": "HG", "speed": 5.0}'
    'lb=0.4 BG 4|{"model": {"lb": 0.4}, "gait": "BG", "speed": 4.0}'
    'lb=0.6 BE 3|{"model": {"lb": 0.6}, "gait": "BE", "speed": 3.0}'
)
port=18182
one() {
    local binary="$1" body="$2"
    local dir; dir="$(mktemp -d)"
    "$binary" serve --addr "127.0.0.1:$port" --db "$dir/gaitd.db" >"$dir/server.log" 2>&1 &
    local server=$!
    for _ in $(seq 1 100); do
        curl -fsS "http://127.0.0.1:$port/healthz" >/dev/null 2>&1 && break
        sleep 0.05
    done
    curl -s -o /dev/null -w '%{http_code} %{time_total}' -X POST "http://127.0.0.1:$port/v1/gaits" \
        -H 'content-type: application/json' -H 'Prefer: wait=10' -d "$body"
    kill "$server" 2>/dev/null || true
    wait "$server" 2>/dev/null || true
    rm -rf "$dir"
}
for case in "${cases[@]}"; do
    label="${case%%|*}" body="${case#*|}"
    for entry in "${binaries[@]}"; do
        printf '%-16s %-4s' "$label" "${entry%%=*}"
        for _ in $(seq 1 "$rounds"); do
            printf '  %s' "$(one "${entry#*=}" "$body")"
        done
        echo
    done
done
