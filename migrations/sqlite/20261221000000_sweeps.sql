-- Design sweeps (POST /v1/sweeps): many models around a base model, each
-- point an atlas job.
--
-- * sweeps: a sweep's request as normalised and its key (the SHA-256 of
--   the base model and that request), so that an identical request finds
--   the sweep made before;
-- * sweep_points: each point's model, in the request's order, and the
--   job that computes its atlas (NULL where its row was kept already);
-- * model_summaries: a model's row of a sweep table, computed once from
--   its atlas of this atlas version (it depends on nothing else);
-- * jobs.sweep_id: the sweep that queued an atlas job. Sweep jobs have
--   their own bound, one slot, and wait behind every other job.
CREATE TABLE sweeps (
    id          TEXT PRIMARY KEY,
    model_id    TEXT NOT NULL REFERENCES models (id) ON DELETE CASCADE,  -- the base model
    key         TEXT NOT NULL UNIQUE,
    request     TEXT NOT NULL,                 -- JSON: the request as normalised
    created_at  TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);

CREATE TABLE sweep_points (
    sweep_id  TEXT NOT NULL REFERENCES sweeps (id) ON DELETE CASCADE,
    position  INTEGER NOT NULL,
    model_id  TEXT NOT NULL REFERENCES models (id),
    job_id    TEXT,
    PRIMARY KEY (sweep_id, position)
);
CREATE INDEX sweep_points_by_model ON sweep_points (model_id);

CREATE TABLE model_summaries (
    model_id       TEXT PRIMARY KEY REFERENCES models (id) ON DELETE CASCADE,
    atlas_version  INTEGER NOT NULL,
    summary        TEXT NOT NULL               -- JSON: gaitd_core::sweep::SweepRow
);

ALTER TABLE jobs ADD COLUMN sweep_id TEXT;
