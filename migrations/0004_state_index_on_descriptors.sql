-- The index an import finds a state it already holds by, keyed on the
-- state's entry speed and turn angle (derived from the shape and stored
-- with it) instead of the shape's whole text: a twelfth of its size (it was
-- a fifth of the library's file), so an import writes and sorts far less.
-- The check itself still compares the shape and the label, in the row.
DROP INDEX IF EXISTS maneuvers_by_state;
CREATE INDEX maneuvers_by_state ON maneuvers (entry_speed_mps, turn_angle_deg);
