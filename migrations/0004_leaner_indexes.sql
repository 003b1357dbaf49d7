-- Leaner indexes: less for an import to write and sort, and for a Q update
-- to maintain.
--
-- The index an import finds a state it already holds by, keyed on the
-- state's entry speed and turn angle (derived from the shape and stored
-- with it) instead of the shape's whole text: about a tenth of its size (it
-- was a fifth of the library's file). The check itself still compares the
-- shape and the label, in the row.
DROP INDEX IF EXISTS maneuvers_by_state;
CREATE INDEX maneuvers_by_state ON maneuvers (entry_speed_mps, turn_angle_deg);

-- No query reads primitives by Q (the list's Q filter pages by id, the
-- statistics scan the table), while every Q update and every imported
-- primitive paid for this index.
DROP INDEX IF EXISTS primitives_by_q;
