-- How each model's atlas was started (in-place hop, or parameter homotopy
-- from the fore-aft symmetric model, sample by sample): atlas::Seeding as
-- JSON. NULL for atlases stored before this column existed.
ALTER TABLE models ADD COLUMN atlas_seeding TEXT;
