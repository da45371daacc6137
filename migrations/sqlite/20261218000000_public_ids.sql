-- Orbit and branch ids are public, and an orbit's trajectory is served as
-- immutable (a client may keep it for a year under its URL): an id must
-- never name another row. An INTEGER PRIMARY KEY without AUTOINCREMENT
-- takes the largest id + 1, so the ids of the last rows deleted (a wider
-- atlas replacing a narrower one deletes its branches and orbits) would
-- come back. The last id handed out is kept here instead and every
-- insert takes the next one (store::next_id).
CREATE TABLE id_sequences (
    name  TEXT PRIMARY KEY,
    last  INTEGER NOT NULL
);
INSERT INTO id_sequences (name, last) SELECT 'orbits', COALESCE(MAX(id), 0) FROM orbits;
INSERT INTO id_sequences (name, last) SELECT 'branches', COALESCE(MAX(id), 0) FROM branches;
