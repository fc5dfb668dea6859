//! A cache a stage keeps beside its state: results of pure lookups of the
//! stage, found once and looked up after. It is not part of the stage's
//! state: a copy starts empty, it never makes two stages differ, and a
//! lookup it cannot take (the cache in use) computes instead.

use std::cell::RefCell;

#[derive(Default)]
pub(crate) struct Memo<T>(RefCell<T>);

impl<T> Memo<T> {
    /// What `find` reads from the cache, if it is free.
    pub(crate) fn read<R>(&self, find: impl FnOnce(&T) -> Option<R>) -> Option<R> {
        self.0.try_borrow().ok().and_then(|m| find(&m))
    }

    /// Stores into the cache with `keep`, if it is free.
    pub(crate) fn write(&self, keep: impl FnOnce(&mut T)) {
        if let Ok(mut m) = self.0.try_borrow_mut() {
            keep(&mut m);
        }
    }
}

impl<T: Default> Clone for Memo<T> {
    fn clone(&self) -> Self {
        Memo::default()
    }
}

impl<T> PartialEq for Memo<T> {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl<T> std::fmt::Debug for Memo<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Memo")
    }
}

/// Up to `N` values by key, in storage allocated once (a lookup or a store
/// never allocates); once full, a new key takes the oldest key's place
/// ([`Keyed::entry`]) or is not kept ([`Keyed::entry_if_room`]).
pub(crate) struct Keyed<K, V, const N: usize> {
    items: Box<[(K, V)]>,
    len: usize,
    next: usize,
}

impl<K: Copy + Default + PartialEq, V: Clone + Default, const N: usize> Default for Keyed<K, V, N> {
    fn default() -> Self {
        Keyed {
            items: vec![(K::default(), V::default()); N].into_boxed_slice(),
            len: 0,
            next: 0,
        }
    }
}

impl<K: Copy + Default + PartialEq, V: Clone + Default, const N: usize> Keyed<K, V, N> {
    pub(crate) fn get(&self, key: K) -> Option<&V> {
        self.items[..self.len]
            .iter()
            .find(|(k, _)| *k == key)
            .map(|(_, v)| v)
    }

    /// The value of `key`, a fresh default one if the key is new and there
    /// is room for it; None once every place is taken by other keys.
    pub(crate) fn entry_if_room(&mut self, key: K) -> Option<&mut V> {
        let i = match self.items[..self.len].iter().position(|(k, _)| *k == key) {
            Some(i) => i,
            None if self.len < N => {
                self.len += 1;
                self.items[self.len - 1] = (key, V::default());
                self.len - 1
            }
            None => return None,
        };
        Some(&mut self.items[i].1)
    }

    /// The value of `key`, a fresh default one if the key is new.
    pub(crate) fn entry(&mut self, key: K) -> &mut V {
        let i = match self.items[..self.len].iter().position(|(k, _)| *k == key) {
            Some(i) => i,
            None => {
                let i = if self.len < N {
                    self.len += 1;
                    self.len - 1
                } else {
                    let i = self.next;
                    self.next = (i + 1) % N;
                    i
                };
                self.items[i] = (key, V::default());
                i
            }
        };
        &mut self.items[i].1
    }
}

/// A key that picks its own place in a [`Slots`] table.
pub(crate) trait Slot: Copy + PartialEq {
    /// Mixed bits of the key; the table takes the place they name.
    fn mix(&self) -> u64;
}

/// Up to `N` values by key (`N` a power of two), each key in the one place
/// its bits name: a lookup reads one place, a store overwrites it. For
/// caches read far more often than written, where a scan of
/// [`Keyed`]'s places would cost more than what it saves.
pub(crate) struct Slots<K, V, const N: usize> {
    items: Box<[Option<(K, V)>]>,
}

impl<K: Slot, V: Clone, const N: usize> Default for Slots<K, V, N> {
    fn default() -> Self {
        const { assert!(N.is_power_of_two()) };
        Slots {
            items: vec![None; N].into_boxed_slice(),
        }
    }
}

impl<K: Slot, V: Clone, const N: usize> Slots<K, V, N> {
    fn place(key: &K) -> usize {
        // The high bits of a multiplicative hash.
        (key.mix().wrapping_mul(0x9E37_79B9_7F4A_7C15) >> (64 - N.trailing_zeros())) as usize
    }

    pub(crate) fn get(&self, key: K) -> Option<&V> {
        match &self.items[Self::place(&key)] {
            Some((k, v)) if *k == key => Some(v),
            _ => None,
        }
    }

    pub(crate) fn put(&mut self, key: K, value: V) {
        self.items[Self::place(&key)] = Some((key, value));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    impl Slot for (u64, u64) {
        fn mix(&self) -> u64 {
            self.0 ^ self.1.rotate_left(32)
        }
    }

    /// A table keeps the last value stored for each key until another key
    /// takes its place, and never answers for a key with another's value.
    #[test]
    fn slots_answer_only_for_their_own_key() {
        let mut t: Slots<(u64, u64), u64, 8> = Slots::default();
        for i in 0..100_u64 {
            t.put((i, 7 * i), i);
            assert_eq!(t.get((i, 7 * i)), Some(&i));
            for j in 0..i {
                assert!(t.get((j, 7 * j)).is_none_or(|v| *v == j));
                assert!(t.get((j, 7 * j + 1)).is_none());
            }
        }
    }
}
