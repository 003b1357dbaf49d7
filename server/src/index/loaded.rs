//! The whole library as the store reads it for the index (at start, after
//! an import that replaced it), in columns: one allocation per column, not
//! one action list per maneuver — a million small lists cost more to
//! allocate, fill and free than building the index from them.

use swoop_core::maneuver::ManeuverState;

/// A stored maneuver without its actions (they are the library's column).
#[derive(Debug, Clone, PartialEq)]
pub struct LoadedManeuver {
    pub id: i64,
    pub state: ManeuverState,
    pub nominal_duration_s: f64,
}

/// A stored action as a lookup reads it (its profiles stay in the store).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadedAction {
    pub primitive_id: i64,
    pub duration_s: f64,
    pub q: f64,
    pub visits: u64,
}

/// Maneuvers by ascending id (unique), each with its actions by ordinal.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct LoadedLibrary {
    maneuvers: Vec<LoadedManeuver>,
    /// Maneuver i's actions are `actions[first_action[i]..first_action[i + 1]]`.
    first_action: Vec<usize>,
    actions: Vec<LoadedAction>,
}

/// An action whose owner is not among the maneuvers: `(primitive_id, maneuver_id)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Orphan {
    pub primitive_id: i64,
    pub maneuver_id: i64,
}

impl LoadedLibrary {
    /// The library of `maneuvers` (ascending unique ids) and `actions`,
    /// `owners[k]` being the maneuver of `actions[k]`; actions grouped by
    /// ascending owner, each maneuver's in ordinal order. The first action
    /// owned by no maneuver is an error.
    pub fn new(maneuvers: Vec<LoadedManeuver>, owners: &[i64], actions: Vec<LoadedAction>) -> Result<Self, Orphan> {
        assert_eq!(owners.len(), actions.len(), "one owner per action");
        assert!(
            maneuvers.windows(2).all(|w| w[0].id < w[1].id),
            "maneuvers come by ascending unique id"
        );
        let orphan = |k: usize| Orphan {
            primitive_id: actions[k].primitive_id,
            maneuver_id: owners[k],
        };
        let mut first_action = Vec::with_capacity(maneuvers.len() + 1);
        let mut at = 0;
        for m in &maneuvers {
            // Everything owned by a smaller id was taken by an earlier maneuver.
            if at < owners.len() && owners[at] < m.id {
                return Err(orphan(at));
            }
            first_action.push(at);
            while at < owners.len() && owners[at] == m.id {
                at += 1;
            }
        }
        if at < owners.len() {
            return Err(orphan(at));
        }
        first_action.push(at);
        Ok(LoadedLibrary {
            maneuvers,
            first_action,
            actions,
        })
    }

    pub fn len(&self) -> usize {
        self.maneuvers.len()
    }

    pub fn is_empty(&self) -> bool {
        self.maneuvers.is_empty()
    }

    pub fn maneuvers(&self) -> &[LoadedManeuver] {
        &self.maneuvers
    }

    /// Maneuver i's actions, by ordinal.
    pub fn actions(&self, i: usize) -> &[LoadedAction] {
        &self.actions[self.first_action[i]..self.first_action[i + 1]]
    }

    pub fn action_count(&self) -> usize {
        self.actions.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swoop_core::Vector3;

    fn maneuver(id: i64) -> LoadedManeuver {
        LoadedManeuver {
            id,
            state: ManeuverState {
                entry_speed_mps: id as f64,
                shape_m: [Vector3::zeros(); swoop_core::maneuver::SHAPE_POINTS],
            },
            nominal_duration_s: 1.0,
        }
    }

    fn action(primitive_id: i64) -> LoadedAction {
        LoadedAction {
            primitive_id,
            duration_s: 0.5,
            q: 0.1 * primitive_id as f64,
            visits: 1,
        }
    }

    #[test]
    fn each_maneuver_gets_the_actions_it_owns_and_an_orphan_is_named() {
        let ms = || vec![maneuver(2), maneuver(5), maneuver(9)];
        let lib = LoadedLibrary::new(ms(), &[2, 2, 9], vec![action(10), action(11), action(12)]).unwrap();
        assert_eq!(lib.len(), 3);
        assert_eq!(lib.action_count(), 3);
        let ids = |i| lib.actions(i).iter().map(|a| a.primitive_id).collect::<Vec<_>>();
        assert_eq!((ids(0), ids(1), ids(2)), (vec![10, 11], vec![], vec![12]));

        for (owners, orphan) in [([1, 2], (20, 1)), ([2, 7], (21, 7)), ([9, 12], (21, 12))] {
            let error = LoadedLibrary::new(ms(), &owners, vec![action(20), action(21)]).unwrap_err();
            assert_eq!((error.primitive_id, error.maneuver_id), orphan, "owners {owners:?}");
        }
        assert!(LoadedLibrary::new(Vec::new(), &[], Vec::new()).unwrap().is_empty());
    }
}
