#!/usr/bin/env bash
# Cached trajectory GET under load (issue #12): builds the release binary,
# starts `gaitd serve` on a temp database, solves one orbit (BG at apex
# speed 5 on the reference model), then runs wrk with 200 connections for
# 20 s on its trajectory (rate_hz=500, strides=2) as JSON and as CSV,
# each plain and with `Accept-Encoding: gzip` (what browsers, Go, Python
# requests and curl --compressed send), and prints req/s and latency
# percentiles.
#
#   benches/trajectory_load.sh                 # this tree
#   OLD=50ea6ae benches/trajectory_load.sh     # and a commit before, side by side
#
# OLD builds that commit in a git worktree under /tmp with its own target
# dir (a cold build: minutes). Needs wrk (`apt-get install -y wrk`) and
# curl. DURATION and CONNECTIONS override 20s and 200.
set -euo pipefail
cd "$(dirname "$0")/.."
root="$(pwd)"
duration="${DURATION:-20s}"
connections="${CONNECTIONS:-200}"
command -v wrk >/dev/null || { echo "error: wrk is missing (apt-get install -y wrk)" >&2; exit 1; }

cargo build --release --bin gaitd >&2
binaries=("new=$root/target/release/gaitd")
if [ -n "${OLD:-}" ]; then
    old_tree="/tmp/gaitd-bench-old-$OLD"
    [ -d "$old_tree" ] || git worktree add --detach "$old_tree" "$OLD" >&2
    (cd "$old_tree" && cargo build --release --bin gaitd --target-dir /tmp/gaitd-bench-old-target >&2)
    binaries=("old=/tmp/gaitd-bench-old-target/release/gaitd" "${binaries[@]}")
fi

port=18181
run_one() {
    local label="$1" binary="$2"
    local dir; dir="$(mktemp -d)"
    "$binary" serve --addr "127.0.0.1:$port" --db "$dir/gaitd.db" >"$dir/server.log" 2>&1 &
    local server=$!
    trap 'kill "$server" 2>/dev/null || true' RETURN
    for _ in $(seq 1 100); do
        curl -fsS "http://127.0.0.1:$port/healthz" >/dev/null 2>&1 && break
        sleep 0.1
    done
    local body='{"gait": "BG", "speed": 5.0}' orbit=""
    for _ in $(seq 1 600); do
        orbit="$(curl -s -X POST "http://127.0.0.1:$port/v1/gaits" -H 'content-type: application/json' -d "$body" |
            python3 -c 'import json,sys; d=json.load(sys.stdin); print(d["id"] if "orbits" in d else "")')"
        [ -n "$orbit" ] && break
        sleep 0.5
    done
    [ -n "$orbit" ] || { echo "error: no orbit from $label" >&2; return 1; }
    for format in json csv; do
      for coding in identity gzip; do
        local url="http://127.0.0.1:$port/v1/orbits/$orbit/trajectory?rate_hz=500&strides=2&format=$format"
        local accept="Accept-Encoding: $coding"
        local bytes; bytes="$(curl -s -H "$accept" "$url" | wc -c)"
        curl -s -H "$accept" "$url" >/dev/null # the first render, outside the measurement
        local out; out="$(wrk -t 2 -c "$connections" -d "$duration" --latency -H "$accept" "$url")"
        local rps p50 p90 p99 errors
        rps="$(awk '/Requests\/sec/ {print $2}' <<<"$out")"
        p50="$(awk '$1 == "50%" {print $2}' <<<"$out")"
        p90="$(awk '$1 == "90%" {print $2}' <<<"$out")"
        p99="$(awk '$1 == "99%" {print $2}' <<<"$out")"
        errors="$(grep -E 'Non-2xx|Socket errors' <<<"$out" | tr -s ' ' | paste -sd ';' || true)"
        printf '%-4s %-4s %-8s %9s B  %10s req/s  p50 %8s  p90 %8s  p99 %8s  %s\n' \
            "$label" "$format" "$coding" "$bytes" "$rps" "$p50" "$p90" "$p99" "${errors:-0 errors}"
      done
    done
    kill "$server" 2>/dev/null || true
    wait "$server" 2>/dev/null || true
    rm -rf "$dir"
}

echo "wrk -c $connections -d $duration --latency, rate_hz=500&strides=2, BG at speed 5 (reference model); load average: $(cut -d' ' -f1-3 /proc/loadavg)"
for entry in "${binaries[@]}"; do
    run_one "${entry%%=*}" "${entry#*=}"
done
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
