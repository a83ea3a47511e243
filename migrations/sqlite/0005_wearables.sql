-- Which streams each activity episode's answers came from: `skeleton` (every episode before the
-- wearable), `skeleton+inertial` or `inertial` (the skeleton lost, the wearable still worn).
ALTER TABLE activity_episodes ADD COLUMN modalities TEXT NOT NULL DEFAULT 'skeleton'
    CHECK (modalities IN ('skeleton', 'inertial', 'skeleton+inertial'));
-- The skeleton-and-wearable model (decision-level fusion) is a model kind of its own. SQLite
-- cannot change a CHECK constraint: the table is rebuilt with the new one.
CREATE TABLE models_new (
    id         INTEGER PRIMARY KEY,
    kind       TEXT NOT NULL CHECK (kind IN ('posture', 'activity', 'interaction', 'multimodal')),
    version    TEXT NOT NULL,
    artifact   BLOB NOT NULL,
    metrics    TEXT NOT NULL DEFAULT '{}',
    active     BOOLEAN NOT NULL DEFAULT FALSE,
    created_at INTEGER NOT NULL,
    UNIQUE (kind, version)
);
INSERT INTO models_new (id, kind, version, artifact, metrics, active, created_at)
    SELECT id, kind, version, artifact, metrics, active, created_at FROM models;
DROP TABLE models;
ALTER TABLE models_new RENAME TO models;
CREATE UNIQUE INDEX models_one_active_per_kind ON models (kind) WHERE active;
