#!/usr/bin/env bash
# Replicas on one PostgreSQL database (issue #17): the wall time of a
# sweep of 100 models (one `POST /v1/sweeps` to the first replica, a grid
# of k in [8, 11.96]: 100 atlas jobs) with 1, 2 and 3 `gaitd serve`
# replicas (one worker each), the POST of the largest sweep (4096
# points), and the shared queue's claim latency (from a job's row being
# written to a replica logging that it claimed it, and the claim statement
# alone).
#
#   benches/replicas.sh             # MODELS=100 ROUNDS=1 by default
#   ATLASES=1 benches/replicas.sh   # 100 separate POST /v1/models instead of a sweep
#   SCALING=0 benches/replicas.sh   # the sweep POST and the claim latency only
#
# Starts its own PostgreSQL server (.ci/postgres, on a free port) and a
# fresh database per run. The machine has 2 cores and an atlas uses both,
# so past two replicas the wall time cannot drop: that is the point to
# read off it.
set -euo pipefail
cd "$(dirname "$0")/.."
models="${MODELS:-100}"
rounds="${ROUNDS:-1}"

cargo build --release --bin gaitd >&2
pgdir="$(mktemp -d)"
server="$(.ci/postgres start "$pgdir")"
pids=()
cleanup() {
    for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null || true; done
    .ci/postgres stop "$pgdir" 2>/dev/null || true
}
trap cleanup EXIT

# The claim delays of the jobs in database $2 whose replicas logged to
# directory $1: from each job's row (its created_at) to the replica's
# "claimed job" line.
claim_delays() {
    local logs="$1" url="$2"
    psql -tA -F ' ' "$url" -c "SELECT id, created_at FROM jobs" >"$logs/created.txt"
    python3 - "$logs" <<'EOF'
import datetime, glob, re, sys
logs = sys.argv[1]
created = {}
for line in open(f"{logs}/created.txt"):
    job, at = line.split()
    created[job] = datetime.datetime.strptime(at, "%Y-%m-%dT%H:%M:%S.%fZ")
delays = []
for path in glob.glob(f"{logs}/r*.log"):
    for line in open(path):
        line = re.sub(r"\x1b\[[0-9;]*m", "", line)
        if "claimed job" not in line:
            continue
        stamp = datetime.datetime.strptime(line.split()[0][:26], "%Y-%m-%dT%H:%M:%S.%f")
        delays.append((stamp - created[re.search(r"job=(\w+)", line).group(1)]).total_seconds() * 1000)
delays.sort()
print(f"claim after the row: p50 {delays[len(delays) // 2]:.1f} ms, min {delays[0]:.1f} ms, "
      f"max {delays[-1]:.1f} ms over {len(delays)} claims")
EOF
}

# A new database $1 on the server; its URL.
new_database() {
    psql -q "$server" -c "CREATE DATABASE $1" >/dev/null
    echo "${server%/postgres}/$1"
}

# Starts $1 replicas r1..rN on database $2, logging to directory $3, on
# ports $4+1.., with one worker each and the environment's other
# settings; waits until each answers.
start_replicas() {
    local n="$1" url="$2" logs="$3" base="$4"
    pids=()
    for i in $(seq 1 "$n"); do
        GAITD_DB="$url" GAITD_REPLICA_ID="r$i" GAITD_JOBS=1 RUST_LOG=gaitd=info \
            target/release/gaitd serve --addr "127.0.0.1:$((base + i))" >"$logs/r$i.log" 2>&1 &
        pids+=($!)
    done
    for i in $(seq 1 "$n"); do
        for _ in $(seq 1 200); do
            curl -fsS "http://127.0.0.1:$((base + i))/healthz" >/dev/null 2>&1 && break
            sleep 0.05
        done
    done
}

stop_replicas() {
    for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null || true; done
    for pid in "${pids[@]}"; do wait "$pid" 2>/dev/null || true; done
    pids=()
}

# Waits until database $1 has no unfinished job, reading it every $2 s.
drain() {
    while [ "$(psql -tA "$1" -c "SELECT COUNT(*) FROM jobs WHERE status IN ('queued', 'running')")" != 0 ]; do
        sleep "$2"
    done
}

run() {
    local n="$1" round="$2"
    local url; url="$(new_database "gaitd_bench_${n}_${round}")"
    local logs; logs="$(mktemp -d)"
    GAITD_MAX_PENDING_JOBS=1000 start_replicas "$n" "$url" "$logs" 18300
    local start; start=$(date +%s.%N)
    if [ "${ATLASES:-0}" = 1 ]; then
        for j in $(seq 0 $((models - 1))); do
            local port=$((18301 + j % n))
            local k; k=$(python3 -c "print(8.0 + 0.04 * $j)")
            curl -fsS -o /dev/null -X POST "http://127.0.0.1:$port/v1/models" \
                -H 'content-type: application/json' -d "{\"model\": {\"k\": $k}}"
        done
    else
        local top; top=$(python3 -c "print(8.0 + 0.04 * ($models - 1))")
        curl -fsS -o /dev/null -X POST "http://127.0.0.1:18301/v1/sweeps" \
            -H 'content-type: application/json' -d "{\"grid\": {\"k\": [8.0, $top, $models]}}"
    fi
    drain "$url" 0.1
    local end; end=$(date +%s.%N)
    local failed; failed=$(psql -tA "$url" -c "SELECT COUNT(*) FROM jobs WHERE status <> 'succeeded'")
    local per; per=$(psql -tA "$url" -c "SELECT string_agg(lease_owner || ':' || n, ' ') FROM (SELECT lease_owner, COUNT(*) AS n FROM jobs GROUP BY 1 ORDER BY 1) t")
    local again; again=$(psql -tA "$url" -c "SELECT COUNT(*) FROM jobs WHERE attempts <> 1")
    # Here mostly the time a job waits for a busy replica.
    local latency; latency="$(claim_delays "$logs" "$url")"
    local what; what=$([ "${ATLASES:-0}" = 1 ] && echo "atlases (POST /v1/models each)" || echo "atlases (one sweep)")
    printf '%d replica(s), round %d: %d %s in %.1f s; not succeeded: %s, run twice: %s; per replica: %s; %s\n' \
        "$n" "$round" "$models" "$what" "$(python3 -c "print($end - $start)")" "$failed" "$again" "$per" "$latency"
    stop_replicas
}

# SCALING=0 skips the scaling runs (only the claim latency).
if [ "${SCALING:-1}" = 1 ]; then
    for round in $(seq 1 "$rounds"); do
        for n in 1 2 3; do
            run "$n" "$round"
        done
    done
fi

# Claim latency with free replicas: 20 cheap jobs (PF at 1 on new
# models), one at a time, each POSTed to the next of three idle replicas;
# from the job's row to the replica's "claimed job" log line.
url="$(new_database gaitd_bench_idle)"
logs="$(mktemp -d)"
start_replicas 3 "$url" "$logs" 18400
for j in $(seq 0 19); do
    curl -fsS -o /dev/null -X POST "http://127.0.0.1:$((18401 + j % 3))/v1/gaits" -H 'content-type: application/json' \
        -d "{\"model\": {\"J\": $(python3 -c "print(1.5 + 0.01 * $j)")}, \"gait\": \"PF\", \"speed\": 1.0}"
    drain "$url" 0.05
done
echo "free replicas: $(claim_delays "$logs" "$url")"
stop_replicas

# The largest sweep (4096 points, a 64 x 64 grid) POSTed to an idle
# replica: the wall time of the POST, which records the sweep, its points
# and their 4096 jobs in one transaction (the replica is stopped after).
big="$(new_database gaitd_bench_big)"
start_replicas 1 "$big" "$logs" 18500
t0=$(date +%s.%N)
curl -fsS -o /dev/null -X POST "http://127.0.0.1:18501/v1/sweeps" -H 'content-type: application/json' \
    -d '{"grid": {"k": [8.0, 12.0, 64], "J": [1.5, 2.5, 64]}}'
t1=$(date +%s.%N)
stop_replicas
echo "POST of a 4096-point sweep: $(python3 -c "print(f'{$t1 - $t0:.2f}')") s"

# The claim statement alone (a copy of Store::claim_job's, sweep points
# allowed, so that it can be timed apart), on a queue of 1000 waiting
# jobs, and then with the 4096 sweep points of the largest sweep waiting
# behind them as well: pgbench, one client, 500 claims each rolled back
# (so the queue stays full).
psql -q "$url" -c "INSERT INTO models (id, params) VALUES ('m', '{}');
    INSERT INTO jobs (id, model_id, kind, status, dedup_key)
    SELECT 'j' || g, 'm', 'atlas', 'queued', 'k' || g FROM generate_series(1, 1000) g;"
cat >"$logs/claim.sql" <<'EOF2'
BEGIN;
UPDATE jobs SET status = 'running', attempts = attempts + 1, lease_owner = 'bench',
    lease_until = clock_timestamp() + make_interval(secs => 30)
    WHERE id = (SELECT id FROM jobs WHERE (status = 'queued' OR (status = 'running' AND (lease_until IS NULL
        OR lease_until < clock_timestamp()))) ORDER BY (sweep_id IS NOT NULL), seq FOR UPDATE SKIP LOCKED LIMIT 1)
    RETURNING id;
ROLLBACK;
EOF2
pgbench="$(ls -d /usr/lib/postgresql/*/bin | sort -V | tail -n 1)/pgbench"
"$pgbench" -n -c 1 -t 500 -f "$logs/claim.sql" "$url" 2>/dev/null | grep -E "latency average" |
    sed 's/^/claim statement on 1000 waiting jobs (pgbench, BEGIN + claim + ROLLBACK): /'
psql -q "$url" -c "INSERT INTO jobs (id, model_id, kind, status, dedup_key, sweep_id)
    SELECT 's' || g, 'm', 'atlas', 'queued', 's' || g, 'bench' FROM generate_series(1, 4096) g;"
"$pgbench" -n -c 1 -t 500 -f "$logs/claim.sql" "$url" 2>/dev/null | grep -E "latency average" |
    sed 's/^/claim statement on 1000 waiting jobs and 4096 sweep points (pgbench): /'
