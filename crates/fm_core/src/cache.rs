//! The set-ups kept across runs (a plant's step operators, its modal basis,
//! a sweep's shared forcing): the few most recent, by key. A value does not
//! depend on whether it came from the cache; it is built outside the lock, so
//! a slow set-up does not stall the other threads.

use std::sync::Mutex;

/// The `capacity` most recently built values, by key (the oldest dropped
/// first).
pub(crate) struct Recent<K, V> {
    entries: Mutex<Vec<(K, V)>>,
    capacity: usize,
}

impl<K: PartialEq, V: Clone> Recent<K, V> {
    pub(crate) const fn new(capacity: usize) -> Self {
        Recent {
            entries: Mutex::new(Vec::new()),
            capacity,
        }
    }

    /// The value kept for `key`, or the one `make` builds, kept unless it
    /// is an error.
    pub(crate) fn get_or_try<E>(
        &self,
        key: K,
        make: impl FnOnce() -> Result<V, E>,
    ) -> Result<V, E> {
        if let Ok(entries) = self.entries.lock() {
            if let Some((_, v)) = entries.iter().find(|(k, _)| *k == key) {
                return Ok(v.clone());
            }
        }
        let v = make()?;
        if let Ok(mut entries) = self.entries.lock() {
            if !entries.iter().any(|(k, _)| *k == key) {
                if entries.len() >= self.capacity {
                    entries.remove(0);
                }
                entries.push((key, v.clone()));
            }
        }
        Ok(v)
    }

    /// [`Recent::get_or_try`] of a set-up that cannot fail.
    pub(crate) fn get_or(&self, key: K, make: impl FnOnce() -> V) -> V {
        match self.get_or_try(key, || Ok::<V, std::convert::Infallible>(make())) {
            Ok(v) => v,
            Err(never) => match never {},
        }
    }

    /// Drops every value (tests that build a set-up again).
    #[cfg(test)]
    pub(crate) fn clear(&self) {
        if let Ok(mut entries) = self.entries.lock() {
            entries.clear();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;

    #[test]
    fn keeps_the_most_recent_values_and_not_errors() {
        let cache: Recent<u32, u32> = Recent::new(2);
        let built = Cell::new(0);
        let get = |k: u32| {
            cache.get_or(k, || {
                built.set(built.get() + 1);
                10 * k
            })
        };
        assert_eq!((get(1), get(2), get(1)), (10, 20, 10));
        assert_eq!(built.get(), 2);
        // A third key drops the oldest (1), which is then built again.
        assert_eq!((get(3), get(1)), (30, 10));
        assert_eq!(built.get(), 4);
        let failed: Result<u32, &str> = cache.get_or_try(7, || Err("no"));
        assert_eq!(failed, Err("no"));
        assert_eq!(cache.get_or_try(7, || Ok::<_, &str>(70)), Ok(70));
        cache.clear();
        assert_eq!(get(3), 30);
        assert_eq!(built.get(), 5);
    }
}
