-- carebridge schema, SQLite. Times are milliseconds since the Unix epoch (UTC), as INTEGER.
-- Append-only: never edit a migration that has been released; add a new one.

CREATE TABLE persons (
    id          INTEGER PRIMARY KEY,
    name        TEXT NOT NULL,
    created_at  INTEGER NOT NULL
);

CREATE TABLE caregivers (
    id            INTEGER PRIMARY KEY,
    username      TEXT NOT NULL UNIQUE,
    display_name  TEXT NOT NULL,
    password_hash TEXT NOT NULL,
    role          TEXT NOT NULL CHECK (role IN ('caregiver', 'admin')),
    created_at    INTEGER NOT NULL
);

CREATE TABLE caregiver_assignments (
    caregiver_id INTEGER NOT NULL REFERENCES caregivers (id) ON DELETE CASCADE,
    person_id    INTEGER NOT NULL REFERENCES persons (id) ON DELETE CASCADE,
    PRIMARY KEY (caregiver_id, person_id)
);

CREATE TABLE login_sessions (
    token_hash   TEXT PRIMARY KEY,
    caregiver_id INTEGER NOT NULL REFERENCES caregivers (id) ON DELETE CASCADE,
    created_at   INTEGER NOT NULL,
    expires_at   INTEGER NOT NULL,
    revoked_at   INTEGER
);

CREATE TABLE robots (
    id            INTEGER PRIMARY KEY,
    name          TEXT NOT NULL UNIQUE,
    person_id     INTEGER REFERENCES persons (id) ON DELETE SET NULL,
    token_hash    TEXT NOT NULL,
    revoked       BOOLEAN NOT NULL DEFAULT FALSE,
    allowed_ports TEXT NOT NULL DEFAULT '[]',
    created_at    INTEGER NOT NULL,
    last_seen_at  INTEGER
);

CREATE TABLE robot_keys (
    id          INTEGER PRIMARY KEY,
    robot_id    INTEGER NOT NULL REFERENCES robots (id) ON DELETE CASCADE,
    public_key  TEXT NOT NULL,
    fingerprint TEXT NOT NULL UNIQUE,
    created_at  INTEGER NOT NULL
);

CREATE TABLE models (
    id         INTEGER PRIMARY KEY,
    kind       TEXT NOT NULL CHECK (kind IN ('posture', 'activity', 'interaction')),
    version    TEXT NOT NULL,
    artifact   BLOB NOT NULL,
    metrics    TEXT NOT NULL DEFAULT '{}',
    active     BOOLEAN NOT NULL DEFAULT FALSE,
    created_at INTEGER NOT NULL,
    UNIQUE (kind, version)
);
CREATE UNIQUE INDEX models_one_active_per_kind ON models (kind) WHERE active;

CREATE TABLE stream_sessions (
    id         TEXT PRIMARY KEY,
    robot_id   INTEGER NOT NULL REFERENCES robots (id) ON DELETE CASCADE,
    skeleton   TEXT NOT NULL,
    started_at INTEGER NOT NULL,
    ended_at   INTEGER
);

CREATE TABLE activity_episodes (
    id         INTEGER PRIMARY KEY,
    session_id TEXT NOT NULL REFERENCES stream_sessions (id) ON DELETE CASCADE,
    person_id  INTEGER NOT NULL REFERENCES persons (id) ON DELETE CASCADE,
    body       INTEGER NOT NULL,
    label      TEXT NOT NULL,
    confidence REAL NOT NULL,
    start_at   INTEGER NOT NULL,
    end_at     INTEGER NOT NULL,
    model      TEXT NOT NULL,
    UNIQUE (session_id, body, start_at)
);
CREATE INDEX activity_episodes_person_time ON activity_episodes (person_id, start_at);

CREATE TABLE posture_episodes (
    id         INTEGER PRIMARY KEY,
    session_id TEXT NOT NULL REFERENCES stream_sessions (id) ON DELETE CASCADE,
    person_id  INTEGER NOT NULL REFERENCES persons (id) ON DELETE CASCADE,
    body       INTEGER NOT NULL,
    posture    TEXT NOT NULL CHECK (posture IN ('standing', 'sitting', 'lying')),
    start_at   INTEGER NOT NULL,
    end_at     INTEGER NOT NULL,
    model      TEXT NOT NULL,
    UNIQUE (session_id, body, start_at)
);
CREATE INDEX posture_episodes_person_time ON posture_episodes (person_id, start_at);

CREATE TABLE interaction_episodes (
    id         INTEGER PRIMARY KEY,
    session_id TEXT NOT NULL REFERENCES stream_sessions (id) ON DELETE CASCADE,
    person_id  INTEGER NOT NULL REFERENCES persons (id) ON DELETE CASCADE,
    bodies     TEXT NOT NULL,
    label      TEXT NOT NULL,
    confidence REAL NOT NULL,
    start_at   INTEGER NOT NULL,
    end_at     INTEGER NOT NULL,
    model      TEXT NOT NULL,
    UNIQUE (session_id, bodies, start_at)
);
CREATE INDEX interaction_episodes_person_time ON interaction_episodes (person_id, start_at);

CREATE TABLE alerts (
    id              TEXT PRIMARY KEY,
    person_id       INTEGER NOT NULL REFERENCES persons (id) ON DELETE CASCADE,
    robot_id        INTEGER NOT NULL REFERENCES robots (id) ON DELETE CASCADE,
    session_id      TEXT,
    body            INTEGER NOT NULL,
    level           TEXT NOT NULL CHECK (level IN ('warning', 'emergency')),
    state           TEXT NOT NULL CHECK (state IN ('open', 'acknowledged', 'resolved')),
    raised_at       INTEGER NOT NULL,
    updated_at      INTEGER NOT NULL,
    acknowledged_by TEXT,
    acknowledged_at INTEGER,
    resolved_by     TEXT,
    resolved_at     INTEGER,
    note            TEXT,
    model           TEXT NOT NULL
);
CREATE INDEX alerts_person_state ON alerts (person_id, state, raised_at);

-- One row per alert change, in order: the live stream's event ids (SSE Last-Event-ID).
CREATE TABLE alert_events (
    id       INTEGER PRIMARY KEY AUTOINCREMENT,
    alert_id TEXT NOT NULL REFERENCES alerts (id) ON DELETE CASCADE,
    kind     TEXT NOT NULL,
    at       INTEGER NOT NULL
);

CREATE TABLE tunnels (
    id         INTEGER PRIMARY KEY,
    robot_id   INTEGER NOT NULL REFERENCES robots (id) ON DELETE CASCADE,
    port       INTEGER NOT NULL,
    endpoint   TEXT NOT NULL,
    gateway    TEXT NOT NULL,
    opened_at  INTEGER NOT NULL,
    UNIQUE (robot_id, port)
);

CREATE TABLE audit_log (
    id     INTEGER PRIMARY KEY,
    at     INTEGER NOT NULL,
    actor  TEXT NOT NULL,
    action TEXT NOT NULL,
    target TEXT NOT NULL,
    detail TEXT NOT NULL,
    source TEXT
);
CREATE INDEX audit_log_at ON audit_log (at);
