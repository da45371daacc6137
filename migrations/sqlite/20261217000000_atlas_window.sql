-- The apex speed window each model's atlas was computed over (the JSON of
-- gaitd_core::Atlas::window, [min_speed, max_speed]): a gait request at a
-- speed the window does not reach gets a wider atlas. NULL for atlases
-- stored before this column existed, which were computed over the
-- service's default window, [0, 10].
ALTER TABLE models ADD COLUMN atlas_window TEXT;
