-- The offset from a robot's clock to ours, fixed at a session's first frame (ms), so that a
-- resumed session maps robot times to the same instants and rewrites, not duplicates, its episodes.
ALTER TABLE stream_sessions ADD COLUMN clock_offset_ms BIGINT;
