-- Designs (POST /v1/designs): the model nearest to a client's on which a
-- gait exists at a speed, changing only the parameters set free. Cached
-- by model and normalised request (the request's canonical JSON); the
-- answer is the report the client reads, as JSON text, kept as it was
-- computed.
CREATE TABLE designs (
    id          INTEGER PRIMARY KEY,
    model_id    TEXT NOT NULL REFERENCES models (id) ON DELETE CASCADE,
    request     TEXT NOT NULL,                 -- JSON: the normalised request (DesignSpec)
    report      TEXT NOT NULL,                 -- JSON: the answer
    created_at  TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    UNIQUE (model_id, request)
);

-- Existence maps (POST /v1/maps): each gait's speed intervals over a grid
-- of one or two parameters, cached by model and normalised request; the
-- map as JSON and as CSV text, kept as computed.
CREATE TABLE maps (
    id          INTEGER PRIMARY KEY,
    model_id    TEXT NOT NULL REFERENCES models (id) ON DELETE CASCADE,
    request     TEXT NOT NULL,                 -- JSON: the normalised request (gaitd_core::map::MapRequest)
    map         TEXT NOT NULL,                 -- JSON: gaitd_core::map::ExistenceMap
    csv         TEXT NOT NULL,                 -- the same as CSV
    created_at  TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    UNIQUE (model_id, request)
);

-- Jobs of a fourth and a fifth kind, with their requests and results. SQLite cannot
-- change a CHECK, so the table is rebuilt as before; every row is copied
-- with every column, in rowid order, and the index is made again.
CREATE TABLE jobs_new (
    id            TEXT PRIMARY KEY,
    model_id      TEXT NOT NULL REFERENCES models (id) ON DELETE CASCADE,
    kind          TEXT NOT NULL DEFAULT 'gait' CHECK (kind IN ('gait', 'locus', 'atlas', 'design', 'map')),
    gait          TEXT,                        -- gait jobs
    speed         REAL,                        -- gait jobs
    locus         TEXT,                        -- locus jobs: the normalised request as JSON
    design        TEXT,                        -- design jobs: the normalised request as JSON
    map           TEXT,                        -- map jobs: the normalised request as JSON
    status        TEXT NOT NULL
                  CHECK (status IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')),
    progress      TEXT,                        -- last Progress as JSON
    result_orbit  INTEGER REFERENCES orbits (id) ON DELETE SET NULL,
    result_locus  INTEGER REFERENCES loci (id) ON DELETE SET NULL,
    result_design INTEGER REFERENCES designs (id) ON DELETE SET NULL,
    result_map    INTEGER REFERENCES maps (id) ON DELETE SET NULL,
    error         TEXT,                        -- JobFailure as JSON (problem document in older rows)
    attempts      INTEGER NOT NULL DEFAULT 0,  -- times it started running
    created_at    TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    updated_at    TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    CHECK ((kind = 'gait' AND gait IS NOT NULL AND speed IS NOT NULL)
        OR (kind = 'locus' AND locus IS NOT NULL)
        OR (kind = 'atlas' AND gait IS NULL AND speed IS NULL AND locus IS NULL
            AND result_orbit IS NULL AND result_locus IS NULL)
        OR (kind = 'design' AND design IS NOT NULL)
        OR (kind = 'map' AND map IS NOT NULL))
);
INSERT INTO jobs_new (id, model_id, kind, gait, speed, locus, status, progress, result_orbit, result_locus, error,
                      attempts, created_at, updated_at)
    SELECT id, model_id, kind, gait, speed, locus, status, progress, result_orbit, result_locus, error,
           attempts, created_at, updated_at
    FROM jobs ORDER BY rowid;
DROP TABLE jobs;
ALTER TABLE jobs_new RENAME TO jobs;
CREATE INDEX jobs_unfinished ON jobs (status) WHERE status IN ('queued', 'running');
