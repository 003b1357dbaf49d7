//! Labels and primitives for lookup answers. The index names them by id and
//! does not hold them (a million maneuvers' profiles would double its
//! memory); they never change for an id and ids are never reused, so a
//! bounded cache in front of the store serves the ones vehicles keep
//! meeting without a store read.

use super::{App, AppResult};
use crate::index::Lookup;
use std::collections::HashMap;
use std::hash::Hash;
use std::sync::{Arc, Mutex};
use swoop_core::primitive::Primitive;

/// Entries each cache holds at most (two generations of half as many).
const CACHED: usize = 65_536;

/// A bounded map that forgets the least recently used half at a time: new
/// entries go into the young generation; when it is full it becomes the old
/// one (the previous old is dropped), and a hit in the old moves back.
pub struct Generations<K, V> {
    maps: Mutex<(HashMap<K, V>, HashMap<K, V>)>,
    half: usize,
}

impl<K: Eq + Hash + Copy, V: Clone> Generations<K, V> {
    pub fn new(capacity: usize) -> Self {
        Self {
            maps: Mutex::new((HashMap::new(), HashMap::new())),
            half: (capacity / 2).max(1),
        }
    }

    fn maps(&self) -> std::sync::MutexGuard<'_, (HashMap<K, V>, HashMap<K, V>)> {
        // Every operation leaves both maps whole, so a holder that panicked left nothing half-done.
        self.maps.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    pub fn get(&self, key: &K) -> Option<V> {
        let mut maps = self.maps();
        if let Some(v) = maps.0.get(key) {
            return Some(v.clone());
        }
        let v = maps.1.remove(key)?;
        Self::put_young(&mut maps, self.half, *key, v.clone());
        Some(v)
    }

    pub fn put(&self, key: K, value: V) {
        Self::put_young(&mut self.maps(), self.half, key, value);
    }

    fn put_young(maps: &mut (HashMap<K, V>, HashMap<K, V>), half: usize, key: K, value: V) {
        if maps.0.len() >= half {
            maps.1 = std::mem::take(&mut maps.0);
        }
        maps.0.insert(key, value);
    }
}

/// The caches of what answers name.
pub struct Details {
    labels: Generations<i64, Arc<str>>,
    primitives: Generations<i64, Arc<Primitive>>,
}

impl Default for Details {
    fn default() -> Self {
        Self {
            labels: Generations::new(CACHED),
            primitives: Generations::new(CACHED),
        }
    }
}

/// Every answer of `lookups`, alternatives included.
fn each_answer(lookups: &mut [Lookup], f: &mut impl FnMut(&mut Lookup)) {
    for l in lookups.iter_mut() {
        f(l);
        each_answer(&mut l.alternatives, f);
    }
}

impl App {
    /// Fills the maneuver labels and primitives the index's answers name,
    /// from the cache or, for the ones it lacks, the store. An id the store
    /// no longer holds (a library replaced meanwhile) stays unnamed.
    pub async fn fill_details(&self, lookups: &mut [Lookup]) -> AppResult<()> {
        // One pass from the cache; the store is asked only for what it lacked.
        let (mut want_labels, mut want_primitives) = (Vec::new(), Vec::new());
        each_answer(lookups, &mut |l| {
            self.fill_cached(l, &mut want_labels, &mut want_primitives)
        });
        if want_labels.is_empty() && want_primitives.is_empty() {
            return Ok(());
        }
        for ids in [&mut want_labels, &mut want_primitives] {
            ids.sort_unstable();
            ids.dedup();
        }
        // A lookup's few rows are read at once on this thread; many, or
        // whatever that cannot read, through the store's pool.
        let (labels, primitives) = match self.store.details_now(&want_labels, &want_primitives) {
            Some(rows) => rows,
            None => {
                let mut labels = Vec::new();
                if !want_labels.is_empty() {
                    labels = self.store.labels(&want_labels).await?;
                }
                let mut primitives = Vec::new();
                if !want_primitives.is_empty() {
                    primitives = self.store.primitives(&want_primitives).await?;
                }
                (labels, primitives)
            }
        };
        for (id, label) in labels {
            self.details.labels.put(id, Arc::from(label));
        }
        for (id, p) in primitives {
            self.details.primitives.put(id, Arc::new(p));
        }
        let (mut still_labels, mut still_primitives) = (Vec::new(), Vec::new());
        each_answer(lookups, &mut |l| {
            self.fill_cached(l, &mut still_labels, &mut still_primitives)
        });
        Ok(())
    }

    /// Fills what `l` names from the cache; pushes the ids it does not hold.
    fn fill_cached(&self, l: &mut Lookup, labels: &mut Vec<i64>, primitives: &mut Vec<i64>) {
        if let Some(id) = l.maneuver_id.filter(|_| l.maneuver_label.is_none()) {
            match self.details.labels.get(&id) {
                Some(label) => l.maneuver_label = Some(label.to_string()),
                None => labels.push(id),
            }
        }
        if let Some(id) = l.primitive_id.filter(|_| l.primitive.is_none()) {
            match self.details.primitives.get(&id) {
                Some(p) => l.primitive = Some(Primitive::clone(&p)),
                None => primitives.push(id),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Generations;

    #[test]
    fn generations_keep_recent_entries_and_stay_bounded() {
        let g: Generations<u32, u32> = Generations::new(4);
        for k in 0..10 {
            g.put(k, k * 10);
        }
        // Two generations of two: the last four survive, at most.
        assert_eq!(g.get(&9), Some(90));
        assert_eq!(g.get(&8), Some(80));
        assert_eq!(g.get(&0), None);
        let maps = g.maps();
        assert!(maps.0.len() + maps.1.len() <= 4);
    }

    #[test]
    fn a_hit_in_the_old_generation_survives_the_next_turnover() {
        let g: Generations<u32, u32> = Generations::new(4);
        g.put(1, 1);
        g.put(2, 2);
        g.put(3, 3); // 1 and 2 are now old
        assert_eq!(g.get(&1), Some(1)); // back to young, beside 3
        g.put(4, 4); // young (3, 1) turns old
        g.put(5, 5);
        assert_eq!(g.get(&1), Some(1));
        assert_eq!(g.get(&2), None);
    }
}
