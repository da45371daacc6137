-- The two-parameter view: loci (a bifurcation point of a model's atlas
-- followed over one model parameter), cached by model and normalised
-- request, and jobs of two kinds (a gait at a speed, or a locus).
--
-- A locus's curves are the library's `Vec<Locus>` as JSON text, kept as
-- they were computed: the service treats them as opaque JSON. Loci do not
-- reference the atlas rows (an atlas is rewritten as a whole), only the
-- model, by id, and the point by its label.

CREATE TABLE loci (
    id          INTEGER PRIMARY KEY,
    model_id    TEXT NOT NULL REFERENCES models (id) ON DELETE CASCADE,
    label       TEXT NOT NULL,                 -- the bifurcation point (upper case)
    parameter   TEXT NOT NULL,                 -- snake_case name, e.g. com_from_hind_hip
    from_value  REAL NOT NULL,
    to_value    REAL NOT NULL,
    step        REAL NOT NULL,                 -- the spacing, the default made explicit
    loci        TEXT NOT NULL,                 -- JSON: Vec<Locus>
    created_at  TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    UNIQUE (model_id, label, parameter, from_value, to_value, step)
);

-- Jobs gain a kind. A locus job has no gait or speed, and SQLite cannot
-- drop a NOT NULL, so the table is rebuilt; every row is copied (every
-- earlier job is a gait job), in rowid order.
CREATE TABLE jobs_new (
    id            TEXT PRIMARY KEY,
    model_id      TEXT NOT NULL REFERENCES models (id) ON DELETE CASCADE,
    kind          TEXT NOT NULL DEFAULT 'gait' CHECK (kind IN ('gait', 'locus')),
    gait          TEXT,                        -- gait jobs
    speed         REAL,                        -- gait jobs
    locus         TEXT,                        -- locus jobs: the normalised request as JSON
    status        TEXT NOT NULL
                  CHECK (status IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')),
    progress      TEXT,                        -- last Progress as JSON
    result_orbit  INTEGER REFERENCES orbits (id) ON DELETE SET NULL,
    result_locus  INTEGER REFERENCES loci (id) ON DELETE SET NULL,
    error         TEXT,                        -- problem document as JSON
    attempts      INTEGER NOT NULL DEFAULT 0,  -- times it started running
    created_at    TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    updated_at    TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    CHECK ((kind = 'gait' AND gait IS NOT NULL AND speed IS NOT NULL) OR (kind = 'locus' AND locus IS NOT NULL))
);
INSERT INTO jobs_new (id, model_id, kind, gait, speed, status, progress, result_orbit, error, attempts, created_at, updated_at)
    SELECT id, model_id, 'gait', gait, speed, status, progress, result_orbit, error, attempts, created_at, updated_at
    FROM jobs ORDER BY rowid;
DROP TABLE jobs;
ALTER TABLE jobs_new RENAME TO jobs;
CREATE INDEX jobs_unfinished ON jobs (status) WHERE status IN ('queued', 'running');
