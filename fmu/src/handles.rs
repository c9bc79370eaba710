//! The handle table: which `fmi2Component` and `fmi2FMUstate` values are live.
//!
//! A handle given to the master is not an address but an opaque number (a kind tag in
//! the top 16 bits, a serial number below), and every entry point looks it up in one
//! global table behind a `Mutex` before anything else. So:
//! - an unknown value (NULL, a freed handle, a pointer to anything else, an FMU state
//!   passed as a component or the reverse) is refused by a table lookup, without ever
//!   being dereferenced: no layout of the master's memory, or of ours, is relied on,
//!   hence no `#[repr(C)]` type behind a handle;
//! - serial numbers are never reused, so a freed handle stays unknown even when a new
//!   instance is created afterwards (an address could be recycled by the allocator);
//! - the values are non-canonical addresses on x86-64 and aarch64 (bits 48..64 neither
//!   all 0 nor all 1), so a master that wrongly dereferences one faults at once instead
//!   of reading some other object.
//!
//! An instance is an `Arc<Mutex<Instance>>`: a call holds its instance's lock for its
//! duration, so two threads calling the same instance at once (which FMI forbids) or a
//! logger callback that calls back into the instance it is logging for are refused
//! (`Busy`) instead of racing, and fmi2FreeInstance during such a call only drops the
//! table's reference. FMU states are immutable values (`Arc<SlaveState>`), replaced as
//! a whole when a master reuses one in fmi2GetFMUstate; each belongs to the instance
//! that last stored it and is freed with it at the latest.

use std::collections::BTreeMap;
use std::ffi::c_void;
use std::sync::{Arc, Mutex, MutexGuard, TryLockError};

use crate::instance::{Instance, SlaveState};

#[cfg(not(target_pointer_width = "64"))]
compile_error!("handles are 64-bit values: this FMU is built for 64-bit platforms only");

/// Kind tags in the top 16 bits: "NI" for instances, "NS" for FMU states.
const INSTANCE_KIND: u64 = 0x4e49;
const STATE_KIND: u64 = 0x4e53;
const KIND_SHIFT: u32 = 48;
const SERIAL_MASK: u64 = (1 << KIND_SHIFT) - 1;

/// A handle's number (what the master holds, as a pointer-sized value).
pub type Handle = usize;

struct Table {
    /// Next serial number; serials start at 1 and are never reused.
    next_serial: u64,
    instances: BTreeMap<Handle, Arc<Mutex<Instance>>>,
    /// FMU state handle → (owning instance handle, the state).
    states: BTreeMap<Handle, (Handle, Arc<SlaveState>)>,
}

static TABLE: Mutex<Table> = Mutex::new(Table {
    next_serial: 1,
    instances: BTreeMap::new(),
    states: BTreeMap::new(),
});

fn table() -> MutexGuard<'static, Table> {
    // The table's methods do not panic while holding the lock (BTreeMap operations on
    // integers), but a poisoned lock must not make the FMU unusable either.
    TABLE.lock().unwrap_or_else(|e| e.into_inner())
}

impl Table {
    fn new_handle(&mut self, kind: u64) -> Option<Handle> {
        let serial = self.next_serial;
        if serial > SERIAL_MASK {
            return None; // 2^48 handles handed out: refuse rather than reuse one
        }
        self.next_serial += 1;
        usize::try_from((kind << KIND_SHIFT) | serial).ok()
    }
}

/// The handle number of a master-supplied pointer (never dereferenced).
pub fn handle_of(p: *const c_void) -> Handle {
    p.addr()
}

/// The pointer-typed value the master receives for `handle`.
pub fn pointer_of(handle: Handle) -> *mut c_void {
    std::ptr::without_provenance_mut(handle)
}

/// Registers a new instance; `None` only when the serial numbers are exhausted.
pub fn insert_instance(instance: Instance) -> Option<Handle> {
    let mut t = table();
    let h = t.new_handle(INSTANCE_KIND)?;
    t.instances.insert(h, Arc::new(Mutex::new(instance)));
    Some(h)
}

/// Why an instance handle cannot be used.
#[derive(Debug, PartialEq, Eq)]
pub enum Lookup {
    /// Not a live instance of this library (NULL, freed, foreign, an FMU state).
    Unknown,
    /// A live instance already inside a call (another thread, or a callback re-entering).
    Busy,
}

/// Runs `f` on the live instance `h`, holding its lock; the table itself is unlocked
/// while `f` runs, so calls on other instances (other threads) proceed.
pub fn with_instance<R>(h: Handle, f: impl FnOnce(&mut Instance) -> R) -> Result<R, Lookup> {
    let arc = table().instances.get(&h).cloned().ok_or(Lookup::Unknown)?;
    let mut guard = match arc.try_lock() {
        Ok(g) => g,
        // A panic is caught inside every call, so poisoning cannot happen; if it did,
        // the instance is still the instance (its state says fatal).
        Err(TryLockError::Poisoned(e)) => e.into_inner(),
        Err(TryLockError::WouldBlock) => return Err(Lookup::Busy),
    };
    Ok(f(&mut guard))
}

/// Removes instance `h` and the FMU states it owns; `None` if `h` is not live. The
/// instance is returned so the caller can log through it before it is dropped (if a
/// call on it is still running elsewhere, that call keeps it alive until it ends).
pub fn remove_instance(h: Handle) -> Option<Arc<Mutex<Instance>>> {
    let mut t = table();
    let inst = t.instances.remove(&h)?;
    t.states.retain(|_, (owner, _)| *owner != h);
    Some(inst)
}

/// The live FMU state `s`.
pub fn state(s: Handle) -> Option<Arc<SlaveState>> {
    table().states.get(&s).map(|(_, st)| Arc::clone(st))
}

/// Stores `value` under the existing state handle `s` (FMI 2.0 reuse: the master passes
/// a previous state back), now owned by `owner`; false if `s` is not a live state.
pub fn replace_state(s: Handle, owner: Handle, value: SlaveState) -> bool {
    match table().states.get_mut(&s) {
        Some(entry) => {
            *entry = (owner, Arc::new(value));
            true
        }
        None => false,
    }
}

/// Registers a new FMU state owned by `owner`; `None` only when serials are exhausted.
pub fn insert_state(owner: Handle, value: SlaveState) -> Option<Handle> {
    let mut t = table();
    let h = t.new_handle(STATE_KIND)?;
    t.states.insert(h, (owner, Arc::new(value)));
    Some(h)
}

/// Removes the FMU state `s`; false if it is not live.
pub fn remove_state(s: Handle) -> bool {
    table().states.remove(&s).is_some()
}

/// Number of live (instances, FMU states) of this process (tests and diagnostics).
pub fn live_counts() -> (usize, usize) {
    let t = table();
    (t.instances.len(), t.states.len())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::logger::Logger;

    fn new_instance() -> Handle {
        insert_instance(Instance::new(Logger::silent("t"))).expect("handle")
    }

    #[test]
    fn handles_are_tagged_unique_and_never_reused() {
        let a = new_instance();
        let b = new_instance();
        assert_ne!(a, b);
        assert_eq!((a as u64) >> KIND_SHIFT, INSTANCE_KIND);
        assert!(remove_instance(a).is_some());
        let c = new_instance();
        assert_ne!(c, a, "a freed handle is not handed out again");
        assert_eq!(with_instance(a, |_| ()), Err(Lookup::Unknown));
        assert!(remove_instance(a).is_none(), "second free is a no-op");
        for h in [b, c] {
            assert!(remove_instance(h).is_some());
        }
    }

    #[test]
    fn kinds_do_not_mix() {
        let i = new_instance();
        let s = insert_state(i, SlaveState::new()).expect("state handle");
        assert_eq!((s as u64) >> KIND_SHIFT, STATE_KIND);
        assert_eq!(with_instance(s, |_| ()), Err(Lookup::Unknown));
        assert!(state(i).is_none());
        assert!(!remove_state(i));
        assert!(state(s).is_some());
        // Freeing the instance frees the states it owns.
        assert!(remove_instance(i).is_some());
        assert!(state(s).is_none());
    }

    /// A handle is refused while a call on it runs (re-entry from a logger callback).
    #[test]
    fn reentry_is_busy() {
        let i = new_instance();
        let inner = with_instance(i, |_| with_instance(i, |_| ()));
        assert_eq!(inner, Ok(Err(Lookup::Busy)));
        assert!(remove_instance(i).is_some());
    }

    /// Addresses of real objects are never handles (what a foreign pointer looks like).
    #[test]
    fn real_addresses_are_unknown() {
        let buffer = [0u64; 4];
        let h = handle_of(buffer.as_ptr().cast());
        assert_eq!(with_instance(h, |_| ()), Err(Lookup::Unknown));
        assert!(state(h).is_none());
        assert_eq!(with_instance(0, |_| ()), Err(Lookup::Unknown));
    }
}
