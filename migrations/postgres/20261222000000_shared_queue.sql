-- The shared job queue (several replicas on one database, PostgreSQL only):
--
-- * dedup_key: the SHA-256 of what the job computes (model and normalised
--   request); at most one unfinished job per key, whichever replica was
--   asked, so identical requests share one job;
-- * lease_owner, lease_until: the replica running the job (or that ran
--   it last) and until when its lease holds (NULL once the job ended); the owner renews it while it computes (heartbeat), and
--   a job whose lease ran out (its replica died) is claimed again by
--   another. A job is claimed with SELECT ... FOR UPDATE SKIP LOCKED, so
--   two replicas never take the same one.
ALTER TABLE jobs ADD COLUMN dedup_key TEXT;
ALTER TABLE jobs ADD COLUMN lease_owner TEXT;
ALTER TABLE jobs ADD COLUMN lease_until TIMESTAMPTZ;
CREATE UNIQUE INDEX jobs_one_unfinished_per_key ON jobs (dedup_key) WHERE status IN ('queued', 'running');
CREATE INDEX jobs_claimable ON jobs (seq) WHERE status IN ('queued', 'running');
