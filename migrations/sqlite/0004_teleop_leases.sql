-- Which relay process holds a robot's teleoperation lease, until when (ms since the epoch), and
-- for which caregiver: relays acquire it here, so two relay replicas never both grant it.
CREATE TABLE teleop_leases (
    robot_id   INTEGER PRIMARY KEY REFERENCES robots (id) ON DELETE CASCADE,
    holder     TEXT NOT NULL,
    caregiver  TEXT NOT NULL,
    expires_at INTEGER NOT NULL
);
