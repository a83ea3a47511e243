-- Why each fall warning was raised: what the fall detector saw (a sudden or slow descent, a body
-- lost from view as it fell, a body on the floor a minute with no fall seen, or the thesis's rule).
-- Alerts stored before it have none.
ALTER TABLE alerts ADD COLUMN cause TEXT
    CHECK (cause IN ('sudden_descent', 'slow_descent', 'lost_from_view', 'still_down',
                     'lying_after_standing'));
