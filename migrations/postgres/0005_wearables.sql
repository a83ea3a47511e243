-- Which streams each activity episode's answers came from: `skeleton` (every episode before the
-- wearable), `skeleton+inertial` or `inertial` (the skeleton lost, the wearable still worn).
ALTER TABLE activity_episodes ADD COLUMN modalities TEXT NOT NULL DEFAULT 'skeleton'
    CHECK (modalities IN ('skeleton', 'inertial', 'skeleton+inertial'));
-- The skeleton-and-wearable model (decision-level fusion) is a model kind of its own.
ALTER TABLE models DROP CONSTRAINT models_kind_check;
ALTER TABLE models ADD CONSTRAINT models_kind_check
    CHECK (kind IN ('posture', 'activity', 'interaction', 'multimodal'));
