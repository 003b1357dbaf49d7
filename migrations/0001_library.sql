-- The library store: maneuvers (learned states), their primitives (explored
-- actions with Q and visits) and training jobs.
--
-- The numbers a library file carries are declared without a type: SQLite
-- then keeps each double exactly as given (8-byte IEEE), where a REAL column
-- would store whole numbers as integers and turn -0.0 into 0 — an import
-- followed by an export must give the same bytes. Derived descriptors (turn
-- angle, altitude change) are plain REAL.

CREATE TABLE jobs (
    id               INTEGER PRIMARY KEY,
    -- JSON of the job's spec (target, iterations, epsilon, seed).
    spec             TEXT    NOT NULL,
    state            TEXT    NOT NULL CHECK (state IN ('queued', 'running', 'succeeded', 'failed', 'canceled')),
    maneuvers_total  INTEGER NOT NULL DEFAULT 0,
    maneuvers_done   INTEGER NOT NULL DEFAULT 0,
    episodes_total   INTEGER NOT NULL DEFAULT 0,
    episodes_done    INTEGER NOT NULL DEFAULT 0,
    primitives_written INTEGER NOT NULL DEFAULT 0,
    error            TEXT    NOT NULL DEFAULT '',
    created_at       TEXT    NOT NULL,
    started_at       TEXT,
    finished_at      TEXT,
    attempts         INTEGER NOT NULL DEFAULT 0,
    cancel_requested INTEGER NOT NULL DEFAULT 0,
    -- The worker holding the job and until when (unix ms); a lease that
    -- ran out (its worker died) lets another worker take the job over.
    lease_owner      TEXT,
    lease_expires_ms INTEGER
);

CREATE INDEX jobs_by_state ON jobs (state, id);

CREATE TABLE maneuvers (
    id                 INTEGER PRIMARY KEY,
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

CREATE TABLE primitives (
    id             INTEGER PRIMARY KEY,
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

CREATE INDEX primitives_by_q ON primitives (q);

-- The state space indexed in SQLite: an R*Tree over the maneuvers' low-
-- dimensional descriptors (entry speed, turn angle, altitude change), so
-- range queries need no scan. Its id is the maneuver's id.
CREATE VIRTUAL TABLE maneuver_space USING rtree (
    id,
    min_speed_mps, max_speed_mps,
    min_angle_deg, max_angle_deg,
    min_climb_m,   max_climb_m
);
