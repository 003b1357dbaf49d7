-- no-transaction
-- A job item is stored once: that guarantee now rests on a unique index over
-- the maneuvers that have a job, not on the table's UNIQUE (job_id, job_item),
-- into which every imported maneuver (no job: NULL, NULL) wrote an entry of
-- its own — about a sixth of a bulk import's writes, for rows that can never
-- conflict. SQLite cannot drop a table's constraint, so the table is rebuilt
-- as 0002 rebuilt it (https://sqlite.org/lang_altertable.html: foreign keys
-- off, outside a transaction, then one transaction), its AUTOINCREMENT
-- sequence carried over, so no id it ever gave is given again.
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
    -- Which job produced it and as which of the job's maneuvers (unique
    -- among the maneuvers of jobs: `maneuvers_by_job_item`).
    job_id             INTEGER REFERENCES jobs (id),
    job_item           INTEGER,
    created_at         TEXT    NOT NULL
);
INSERT INTO maneuvers_new (id, label, entry_speed_mps, shape_m, nominal_duration_s, turn_angle_deg,
                           altitude_change_m, job_id, job_item, created_at)
    SELECT id, label, entry_speed_mps, shape_m, nominal_duration_s, turn_angle_deg,
           altitude_change_m, job_id, job_item, created_at
    FROM maneuvers;
-- The sequence may stand above every id held (ids freed by a replace).
INSERT INTO sqlite_sequence (name, seq)
    SELECT 'maneuvers_new', 0
    WHERE NOT EXISTS (SELECT 1 FROM sqlite_sequence WHERE name = 'maneuvers_new');
UPDATE sqlite_sequence
    SET seq = max(seq, coalesce((SELECT seq FROM sqlite_sequence WHERE name = 'maneuvers'), 0))
    WHERE name = 'maneuvers_new';
DROP TABLE maneuvers;
ALTER TABLE maneuvers_new RENAME TO maneuvers;
CREATE INDEX maneuvers_by_state ON maneuvers (entry_speed_mps, turn_angle_deg);
CREATE UNIQUE INDEX maneuvers_by_job_item ON maneuvers (job_id, job_item) WHERE job_id IS NOT NULL;

COMMIT;

PRAGMA foreign_keys = ON;
