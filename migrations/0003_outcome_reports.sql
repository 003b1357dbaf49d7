-- Outcomes reported by vehicles (fleet learning), one row per idempotency
-- key: a vehicle that retries a report after a lost answer sends the same
-- (vehicle, flight, turn), and the row already here says it was counted.
-- Not a foreign key to primitives: an `import replace=true` may remove the
-- primitive, and the record of what a fleet reported stays.
CREATE TABLE outcome_reports (
    vehicle_id        TEXT    NOT NULL,
    flight_id         TEXT    NOT NULL,
    turn              INTEGER NOT NULL,
    primitive_id      INTEGER NOT NULL,
    reward            REAL    NOT NULL,
    -- What the vehicle measured (eqs 11-13), when it said.
    time_s            REAL,
    mean_deviation_m  REAL,
    goal_deviation_m  REAL,
    crashed           INTEGER,
    reported_at       TEXT    NOT NULL,
    PRIMARY KEY (vehicle_id, flight_id, turn)
) WITHOUT ROWID;

CREATE INDEX outcome_reports_by_primitive ON outcome_reports (primitive_id);
