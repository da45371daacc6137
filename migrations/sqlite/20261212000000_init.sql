-- The gait store: models (content-addressed), their atlases (branches,
-- orbits, bifurcations) and the jobs that compute them.
--
-- Orbit vectors and multipliers are little-endian f64 BLOBs, so that a
-- cached orbit reads back bit for bit. Branch and bifurcation "idx"
-- columns are the indices inside the atlas (Branch::id, Bifurcation::id);
-- the integer primary keys are the public ids of the API.

CREATE TABLE models (
    id            TEXT PRIMARY KEY,           -- sha256 of params, 16 hex chars
    params        TEXT NOT NULL,              -- canonical parameter JSON
    atlas_status  TEXT NOT NULL DEFAULT 'none'
                  CHECK (atlas_status IN ('none', 'ready', 'failed')),
    atlas_error   TEXT,
    created_at    TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    atlas_at      TEXT
);

CREATE TABLE branches (
    id                INTEGER PRIMARY KEY,
    model_id          TEXT NOT NULL REFERENCES models (id) ON DELETE CASCADE,
    idx               INTEGER NOT NULL,
    gait              TEXT NOT NULL,           -- the gait it is born as
    gaits             TEXT NOT NULL,           -- JSON: every gait along it
    subspace          TEXT NOT NULL,
    parent_idx        INTEGER,
    from_bifurcation  INTEGER,
    mirror_of_idx     INTEGER,
    speed_min         REAL NOT NULL,
    speed_max         REAL NOT NULL,
    stop_reason       TEXT NOT NULL,           -- StopReason as JSON
    UNIQUE (model_id, idx)
);

-- Atlas orbits (branch_id set, seq = position on the branch) and solved
-- orbits (solved = 1: the answer to a request for a gait at a speed).
CREATE TABLE orbits (
    id                INTEGER PRIMARY KEY,
    model_id          TEXT NOT NULL REFERENCES models (id) ON DELETE CASCADE,
    branch_id         INTEGER REFERENCES branches (id) ON DELETE CASCADE,
    seq               INTEGER,
    solved            INTEGER NOT NULL DEFAULT 0,
    request_speed     REAL,                    -- the speed asked for (solved)
    gait              TEXT NOT NULL,
    speed             REAL NOT NULL,
    dphi              REAL NOT NULL,
    period            REAL NOT NULL,
    mean_speed        REAL NOT NULL,
    stable            INTEGER NOT NULL,
    max_abs_residual  REAL NOT NULL,
    orbit             BLOB NOT NULL,           -- 22 f64
    multipliers       BLOB NOT NULL            -- (re, im) pairs of f64
);
CREATE INDEX orbits_by_branch ON orbits (branch_id, seq);
CREATE UNIQUE INDEX orbits_solved ON orbits (model_id, gait, request_speed) WHERE solved = 1;

CREATE TABLE bifurcations (
    id            INTEGER PRIMARY KEY,
    model_id      TEXT NOT NULL REFERENCES models (id) ON DELETE CASCADE,
    idx           INTEGER NOT NULL,
    label         TEXT NOT NULL,
    speed         REAL NOT NULL,
    on_branch_idx INTEGER NOT NULL,
    into_subspace TEXT NOT NULL,
    daughters     TEXT NOT NULL,               -- JSON array of branch idx
    orbit         BLOB NOT NULL,
    UNIQUE (model_id, idx)
);

CREATE TABLE jobs (
    id            TEXT PRIMARY KEY,
    model_id      TEXT NOT NULL REFERENCES models (id) ON DELETE CASCADE,
    gait          TEXT NOT NULL,
    speed         REAL NOT NULL,
    status        TEXT NOT NULL
                  CHECK (status IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')),
    progress      TEXT,                        -- last Progress as JSON
    result_orbit  INTEGER REFERENCES orbits (id) ON DELETE SET NULL,
    error         TEXT,                        -- problem document as JSON
    attempts      INTEGER NOT NULL DEFAULT 0,  -- times it started running
    created_at    TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    updated_at    TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);
CREATE INDEX jobs_unfinished ON jobs (status) WHERE status IN ('queued', 'running');
