-- Design sweeps (POST /v1/sweeps), as migrations/sqlite's sweeps
-- migration: a sweep's request and key, its points' models and jobs,
-- each model's row of a sweep table (computed once from its atlas), and
-- the sweep that queued an atlas job (sweep jobs have their own bound,
-- one slot per replica, and are claimed after every other job).
CREATE TABLE sweeps (
    id          TEXT PRIMARY KEY,
    model_id    TEXT NOT NULL REFERENCES models (id) ON DELETE CASCADE,
    key         TEXT NOT NULL UNIQUE,
    request     TEXT NOT NULL,
    created_at  TEXT NOT NULL
                DEFAULT (to_char(clock_timestamp() AT TIME ZONE 'UTC', 'YYYY-MM-DD"T"HH24:MI:SS.MS"Z"'))
);

CREATE TABLE sweep_points (
    sweep_id  TEXT NOT NULL REFERENCES sweeps (id) ON DELETE CASCADE,
    position  BIGINT NOT NULL,
    model_id  TEXT NOT NULL REFERENCES models (id),
    job_id    TEXT,
    PRIMARY KEY (sweep_id, position)
);
CREATE INDEX sweep_points_by_model ON sweep_points (model_id);

CREATE TABLE model_summaries (
    model_id       TEXT PRIMARY KEY REFERENCES models (id) ON DELETE CASCADE,
    atlas_version  BIGINT NOT NULL,
    summary        TEXT NOT NULL
);

ALTER TABLE jobs ADD COLUMN sweep_id TEXT;
-- The claim's order (every other job first, then sweep points, each by
-- seq), so that a claim does not sort thousands of waiting sweep points.
CREATE INDEX jobs_claim_order ON jobs ((sweep_id IS NOT NULL), seq) WHERE status IN ('queued', 'running');
