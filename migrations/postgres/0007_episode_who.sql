-- Whose each activity and posture episode is: the resident's (the person the robot looks after),
-- a visitor's, or unknown (several people in view, none identified). Episodes stored before it
-- were all taken to be the resident's.
ALTER TABLE activity_episodes ADD COLUMN who TEXT NOT NULL DEFAULT 'resident'
    CHECK (who IN ('resident', 'visitor', 'unknown'));
ALTER TABLE posture_episodes ADD COLUMN who TEXT NOT NULL DEFAULT 'resident'
    CHECK (who IN ('resident', 'visitor', 'unknown'));
