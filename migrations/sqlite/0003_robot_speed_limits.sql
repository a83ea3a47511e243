-- Each robot's teleoperation speed limits: the relay clamps every operator command to them.
ALTER TABLE robots ADD COLUMN max_linear_mps REAL NOT NULL DEFAULT 0.5;
ALTER TABLE robots ADD COLUMN max_angular_rps REAL NOT NULL DEFAULT 1.0;
