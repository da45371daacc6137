-- Admissible gaits only (MODEL.md §2), every symmetry image of a branch,
-- and every orbit of a gait at a speed.
--
-- atlas_version: the version of the atlas algorithm that computed a
-- model's atlas and its solved orbits (gaitd::store::ATLAS_VERSION). An
-- atlas or a solved orbit of another version is not served: the model's
-- atlas is recomputed on the next request (atlases before version 1 could
-- hold orbits that are not gaits). Rows of older versions stay readable by
-- id, so links handed out before keep working.
ALTER TABLE models ADD COLUMN atlas_version INTEGER NOT NULL DEFAULT 0;
ALTER TABLE orbits ADD COLUMN atlas_version INTEGER NOT NULL DEFAULT 0;

-- The leg swap that maps an image branch to mirror_of_idx (the JSON of
-- gaitd::gait::Permutation, e.g. "swap_hind"), NULL for an original branch.
ALTER TABLE branches ADD COLUMN permutation TEXT;

-- A request for a gait at a speed answers every orbit of that gait at that
-- speed; rank 0 is the first (most stable), the job's result_orbit.
ALTER TABLE orbits ADD COLUMN rank INTEGER NOT NULL DEFAULT 0;
DROP INDEX orbits_solved;
CREATE UNIQUE INDEX orbits_solved ON orbits (model_id, gait, request_speed, atlas_version, rank) WHERE solved = 1;

-- The row readiness (GET /readyz) rewrites to see that the database takes
-- writes.
CREATE TABLE health (
    id          INTEGER PRIMARY KEY CHECK (id = 1),
    checked_at  TEXT NOT NULL
);
