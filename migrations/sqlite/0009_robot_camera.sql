-- Which way is up in each robot's camera frames, as the recognizer last found it from people
-- standing straight (JSON: tilt_deg, up, turned, found_at); a new session starts from it.
ALTER TABLE robots ADD COLUMN camera TEXT;
