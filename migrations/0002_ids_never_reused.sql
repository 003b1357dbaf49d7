-- no-transaction
-- Ids are never given twice: maneuvers and primitives become AUTOINCREMENT
-- tables, so an id freed by `import replace=true` is not handed to a new
-- maneuver (a vehicle holding primitive 17 must never get someone else's
-- primitive 17). SQLite cannot add AUTOINCREMENT in place; the tables are
-- rebuilt with the procedure of https://sqlite.org/lang_altertable.html
-- ("making other kinds of table schema changes"): foreign keys off, outside
-- a transaction, then one transaction for the rebuild.
--
-- Also: an index on a maneuver's state, so an import finds a state it
-- already holds without a scan (duplicates are skipped and reported).
PRAGMA foreign_keys = OFF;

BEGIN;

DROP TABLE IF EXISTS maneuvers_new;
CREATE TABLE maneuvers_new (
    id                 INTEGER PRIMARY KEY AUTOINCREMENT,
    label              TEXT    NOT NULL,
    entry_speed_mps            NOT NULL,
    -- The 5 control points of the shape curve, x0 y0 z0 … x4 y4 z4 (m).
    shape_m            TEXT    NOT NULL,
    nominal_duration_s         NOT NULL,
    turn_angle_deg     REAL    NOT NULL,
    altitude_change_m  REAL    NOT NULL,
    -- Which job produced it and as which of the job's maneuvers: unique, so
    -- a job's results land exactly once even when a worker is replaced.
    job_id             INTEGER REFERENCES jobs (id),
    job_item           INTEGER,
    created_at         TEXT    NOT NULL,
    UNIQUE (job_id, job_item)
);
INSERT INTO maneuvers_new (id, label, entry_speed_mps, shape_m, nominal_duration_s, turn_angle_deg,
                           altitude_change_m, job_id, job_item, created_at)
    SELECT id, label, entry_speed_mps, shape_m, nominal_duration_s, turn_angle_deg,
           altitude_change_m, job_id, job_item, created_at
    FROM maneuvers;
DROP TABLE maneuvers;
ALTER TABLE maneuvers_new RENAME TO maneuvers;
CREATE INDEX maneuvers_by_state ON maneuvers (entry_speed_mps, shape_m);

DROP TABLE IF EXISTS primitives_new;
CREATE TABLE primitives_new (
    id             INTEGER PRIMARY KEY AUTOINCREMENT,
    maneuver_id    INTEGER NOT NULL REFERENCES maneuvers (id) ON DELETE CASCADE,
    ordinal        INTEGER NOT NULL,
    duration_s             NOT NULL,
    -- Bézier control values, JSON arrays of 2 or 3 numbers.
    roll_rad       TEXT    NOT NULL,
    pitch_rad      TEXT    NOT NULL,
    yaw_rate_radps TEXT    NOT NULL,
    q                      NOT NULL,
    visits         INTEGER NOT NULL,
    UNIQUE (maneuver_id, ordinal)
);
INSERT INTO primitives_new (id, maneuver_id, ordinal, duration_s, roll_rad, pitch_rad, yaw_rate_radps, q, visits)
    SELECT id, maneuver_id, ordinal, duration_s, roll_rad, pitch_rad, yaw_rate_radps, q, visits
    FROM primitives;
DROP TABLE primitives;
ALTER TABLE primitives_new RENAME TO primitives;
CREATE INDEX primitives_by_q ON primitives (q);

COMMIT;

PRAGMA foreign_keys = ON;
