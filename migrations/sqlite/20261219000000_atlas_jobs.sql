-- Jobs of a third kind: the whole atlas of a model (POST /v1/models). An
-- atlas job has no gait, speed or locus, and no result column of its own
-- (its result is the model's stored atlas). SQLite cannot change a CHECK,
-- so the table is rebuilt as the loci migration did; every row is copied
-- with every column, in rowid order, and the index is made again.
CREATE TABLE jobs_new (
    id            TEXT PRIMARY KEY,
    model_id      TEXT NOT NULL REFERENCES models (id) ON DELETE CASCADE,
    kind          TEXT NOT NULL DEFAULT 'gait' CHECK (kind IN ('gait', 'locus', 'atlas')),
    gait          TEXT,                        -- gait jobs
    speed         REAL,                        -- gait jobs
    locus         TEXT,                        -- locus jobs: the normalised request as JSON
    status        TEXT NOT NULL
                  CHECK (status IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')),
    progress      TEXT,                        -- last Progress as JSON
    result_orbit  INTEGER REFERENCES orbits (id) ON DELETE SET NULL,
    result_locus  INTEGER REFERENCES loci (id) ON DELETE SET NULL,
    error         TEXT,                        -- JobFailure as JSON (problem document in older rows)
    attempts      INTEGER NOT NULL DEFAULT 0,  -- times it started running
    created_at    TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    updated_at    TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    CHECK ((kind = 'gait' AND gait IS NOT NULL AND speed IS NOT NULL)
        OR (kind = 'locus' AND locus IS NOT NULL)
        OR (kind = 'atlas' AND gait IS NULL AND speed IS NULL AND locus IS NULL
            AND result_orbit IS NULL AND result_locus IS NULL))
);
INSERT INTO jobs_new (id, model_id, kind, gait, speed, locus, status, progress, result_orbit, result_locus, error,
                      attempts, created_at, updated_at)
    SELECT id, model_id, kind, gait, speed, locus, status, progress, result_orbit, result_locus, error,
           attempts, created_at, updated_at
    FROM jobs ORDER BY rowid;
DROP TABLE jobs;
ALTER TABLE jobs_new RENAME TO jobs;
CREATE INDEX jobs_unfinished ON jobs (status) WHERE status IN ('queued', 'running');
