//! The handle table: which `fmi2Component` and `fmi2FMUstate` values are live.
//!
//! A handle given to the master is not an address but an opaque number (a kind tag in
//! the top 16 bits, a serial number below), and every entry point checks it before
//! anything else. So:
//! - an unknown value (NULL, a freed handle, a pointer to anything else, an FMU state
//!   passed as a component or the reverse) is refused by a lookup, without ever being
//!   dereferenced: no layout of the master's memory, or of ours, is relied on, hence
//!   no `#[repr(C)]` type behind a handle;
//! - serial numbers are never reused, so a freed handle stays unknown even when a new
//!   instance is created afterwards (an address could be recycled by the allocator);
//! - the values are non-canonical addresses on x86-64 and aarch64 (bits 48..64 neither
//!   all 0 nor all 1), so a master that wrongly dereferences one faults at once instead
//!   of reading some other object.
//!
//! **Instances** live in slots (`Slot`) that are allocated once and never freed, so
//! a call can reach its instance without a global lock: an instance handle's serial is
//! (generation << 16) | slot index, and the slot's one atomic word holds the
//! generation of the instance living in it and whether a call is running on it. A call
//! claims the instance by one compare-and-swap of that word (live and idle → busy) and
//! gives it back by another; a freed or reused slot has another word, so a stale
//! handle fails the swap and is unknown. That costs two atomic operations per call,
//! where a global `Mutex` plus an `Arc` and a per-instance `Mutex` cost six (the FMU's
//! per-step cost is a few hundred ns, of which those were a third; docs/benchmarks.md).
//! The claim also serializes calls on one instance: two threads calling it at once
//! (which FMI forbids) or a logger callback calling back into the instance it is
//! logging for are refused (`Busy`) instead of racing. fmi2FreeInstance during such a
//! call marks the instance, and the running call drops it when it ends.
//!
//! **FMU states** are immutable values (`Arc<SlaveState>`) in a map behind a `Mutex`,
//! replaced as a whole when a master reuses one in fmi2GetFMUstate; each belongs to
//! the instance that last stored it and is freed with it at the latest.

use std::cell::UnsafeCell;
use std::collections::BTreeMap;
use std::ffi::c_void;
use std::sync::atomic::{AtomicPtr, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};

use crate::instance::{Instance, SlaveState};

#[cfg(not(target_pointer_width = "64"))]
compile_error!("handles are 64-bit values: this FMU is built for 64-bit platforms only");

/// Kind tags in the top 16 bits: "NI" for instances, "NS" for FMU states.
const INSTANCE_KIND: u64 = 0x4e49;
const STATE_KIND: u64 = 0x4e53;
const KIND_SHIFT: u32 = 48;
const SERIAL_MASK: u64 = (1 << KIND_SHIFT) - 1;

/// An instance serial is (generation << SLOT_BITS) | slot index: at most 2^16 instances
/// live at once, and 2^32 − 1 instances in turn per slot before it is retired.
const SLOT_BITS: u32 = 16;
const SLOTS: usize = 1 << SLOT_BITS;
const MAX_GENERATION: u64 = (1 << (KIND_SHIFT - SLOT_BITS)) - 1;

/// Flags in the low bits of a slot word; the generation sits above them.
const BUSY: u64 = 1;
const FREE_WHEN_DONE: u64 = 2;
const FLAG_BITS: u32 = 2;

/// A handle's number (what the master holds, as a pointer-sized value).
pub type Handle = usize;

/// The home of one instance at a time. Allocated once, never freed (so a stale handle
/// can always be checked against it), reused with a new generation.
struct Slot {
    /// generation << FLAG_BITS | flags while an instance lives here; 0 when empty.
    word: AtomicU64,
    /// `Some` exactly while `word` is non-zero. Accessed only by the thread that set
    /// BUSY (by the claim in `with_instance` or `remove_instance`), or by
    /// `insert_instance` while the slot is empty and off the free list, under the
    /// table lock.
    instance: UnsafeCell<Option<Instance>>,
}

// SAFETY: `instance` is only touched under the exclusive claim described on the field
// (the word's BUSY bit, taken by compare-and-swap with Acquire and given back with
// Release, or the empty slot owned by the inserter), so no two threads access it at
// once; `Instance` itself is `Send`.
unsafe impl Sync for Slot {}

/// The slots by index, each published once (Release) when first needed.
static SLOT_TABLE: [AtomicPtr<Slot>; SLOTS] =
    [const { AtomicPtr::new(std::ptr::null_mut()) }; SLOTS];

struct Table {
    /// Next serial number of an FMU state; serials start at 1 and are never reused.
    next_state_serial: u64,
    /// Slots allocated so far (indices 0..slots_allocated), and the empty ones.
    slots_allocated: usize,
    free_slots: Vec<usize>,
    /// Generation of the next instance per slot (index → generation); starts at 1.
    next_generation: Vec<u64>,
    live_instances: usize,
    /// FMU state handle → (owning instance handle, the state).
    states: BTreeMap<Handle, (Handle, Arc<SlaveState>)>,
}

static TABLE: Mutex<Table> = Mutex::new(Table {
    next_state_serial: 1,
    slots_allocated: 0,
    free_slots: Vec::new(),
    next_generation: Vec::new(),
    live_instances: 0,
    states: BTreeMap::new(),
});

fn table() -> MutexGuard<'static, Table> {
    // The table's methods do not panic while holding the lock (integer bookkeeping and
    // BTreeMap operations), but a poisoned lock must not make the FMU unusable either.
    TABLE.lock().unwrap_or_else(|e| e.into_inner())
}

fn handle_from(kind: u64, serial: u64) -> Option<Handle> {
    usize::try_from((kind << KIND_SHIFT) | serial).ok()
}

/// The handle number of a master-supplied pointer (never dereferenced).
pub fn handle_of(p: *const c_void) -> Handle {
    p.addr()
}

/// The pointer-typed value the master receives for `handle`.
pub fn pointer_of(handle: Handle) -> *mut c_void {
    std::ptr::without_provenance_mut(handle)
}

/// The slot an instance handle names and the word of its instance (idle), or `None`
/// for anything that is not an instance handle of an allocated slot.
fn slot_of(h: Handle) -> Option<(&'static Slot, u64)> {
    let h = h as u64;
    if h >> KIND_SHIFT != INSTANCE_KIND {
        return None;
    }
    let serial = h & SERIAL_MASK;
    let index = (serial & (SLOTS as u64 - 1)) as usize;
    let generation = serial >> SLOT_BITS;
    if generation == 0 {
        return None;
    }
    let slot = SLOT_TABLE[index].load(Ordering::Acquire);
    // SAFETY: a non-null entry points to a leaked `Slot`, published with Release after
    // its initialization and never freed or replaced.
    let slot: &'static Slot = unsafe { slot.as_ref() }?;
    Some((slot, generation << FLAG_BITS))
}

/// Registers a new instance; `None` when 2^16 instances are live, or the serial
/// numbers are exhausted.
pub fn insert_instance(instance: Instance) -> Option<Handle> {
    let mut t = table();
    let index = match t.free_slots.pop() {
        Some(i) => i,
        None => {
            let i = t.slots_allocated;
            if i == SLOTS {
                return None;
            }
            let slot = Box::leak(Box::new(Slot {
                word: AtomicU64::new(0),
                instance: UnsafeCell::new(None),
            }));
            SLOT_TABLE[i].store(slot, Ordering::Release);
            t.slots_allocated += 1;
            t.next_generation.push(1);
            i
        }
    };
    let generation = t.next_generation[index];
    t.next_generation[index] += 1;
    let slot = SLOT_TABLE[index].load(Ordering::Acquire);
    // SAFETY: allocated above or earlier (never freed).
    let slot: &'static Slot = unsafe { slot.as_ref() }?;
    // SAFETY: the slot is empty (word 0, taken off the free list or new) and only this
    // thread, holding the table lock, can fill it; no call can claim an empty slot.
    unsafe { *slot.instance.get() = Some(instance) };
    slot.word.store(generation << FLAG_BITS, Ordering::Release);
    t.live_instances += 1;
    handle_from(INSTANCE_KIND, (generation << SLOT_BITS) | index as u64)
}

/// Why an instance handle cannot be used.
#[derive(Debug, PartialEq, Eq)]
pub enum Lookup {
    /// Not a live instance of this library (NULL, freed, foreign, an FMU state).
    Unknown,
    /// A live instance already inside a call (another thread, or a callback re-entering).
    Busy,
}

/// Empties a slot whose instance was just taken out, under the claim: back on the free
/// list, unless its generations are used up.
fn release_slot(slot: &'static Slot, h: Handle) {
    let index = ((h as u64) & (SLOTS as u64 - 1)) as usize;
    let mut t = table();
    slot.word.store(0, Ordering::Release);
    t.live_instances -= 1;
    if t.next_generation[index] <= MAX_GENERATION {
        t.free_slots.push(index);
    }
}

/// Gives a claimed instance back at the end of a call (also when `f` unwinds); if
/// fmi2FreeInstance came during the call, drops the instance now.
struct Claim {
    slot: &'static Slot,
    live: u64,
    handle: Handle,
}

impl Drop for Claim {
    fn drop(&mut self) {
        let claimed = self.live | BUSY;
        if let Err(word) = self.slot.word.compare_exchange(
            claimed,
            self.live,
            Ordering::Release,
            Ordering::Relaxed,
        ) {
            debug_assert_eq!(word, claimed | FREE_WHEN_DONE);
            // SAFETY: this thread still holds the claim (BUSY), see `Slot::instance`.
            let instance = unsafe { (*self.slot.instance.get()).take() };
            drop(instance);
            release_slot(self.slot, self.handle);
        }
    }
}

/// Runs `f` on the live instance `h`, claimed for the duration; no global lock is held
/// while `f` runs, so calls on other instances (other threads, or a callback) proceed.
pub fn with_instance<R>(h: Handle, f: impl FnOnce(&mut Instance) -> R) -> Result<R, Lookup> {
    let (slot, live) = slot_of(h).ok_or(Lookup::Unknown)?;
    match slot
        .word
        .compare_exchange(live, live | BUSY, Ordering::Acquire, Ordering::Relaxed)
    {
        Ok(_) => {}
        Err(word) if word == live | BUSY => return Err(Lookup::Busy),
        // Empty, another generation, or freed during a running call.
        Err(_) => return Err(Lookup::Unknown),
    }
    let claim = Claim {
        slot,
        live,
        handle: h,
    };
    // SAFETY: the claim is ours (see `Slot::instance`); the word was live, so it holds
    // an instance.
    let instance = unsafe { (*claim.slot.instance.get()).as_mut() };
    let result = instance.map(f).ok_or(Lookup::Unknown);
    drop(claim);
    result
}

/// What [`remove_instance`] did with a live instance.
pub enum Removed {
    /// It was idle: here it is, for a last log line before it is dropped (boxed: an
    /// instance is a few kB, the other variant nothing).
    Idle(Box<Instance>),
    /// A call on it is running (another thread, or the instance's own callback): that
    /// call drops it when it ends.
    InUse,
}

/// Removes instance `h` and the FMU states it owns; `None` if `h` is not live. Its
/// handle is unknown from now on.
pub fn remove_instance(h: Handle) -> Option<Removed> {
    let (slot, live) = slot_of(h)?;
    let removed = loop {
        match slot
            .word
            .compare_exchange(live, live | BUSY, Ordering::Acquire, Ordering::Relaxed)
        {
            Ok(_) => {
                // SAFETY: claimed by the swap just made (see `Slot::instance`).
                let instance = unsafe { (*slot.instance.get()).take() };
                release_slot(slot, h);
                break Removed::Idle(Box::new(instance?));
            }
            Err(word) if word == live | BUSY => {
                // Busy: leave the drop to the running call. If that call ended in
                // between, the swap fails and the loop claims the idle instance.
                if slot
                    .word
                    .compare_exchange(
                        word,
                        word | FREE_WHEN_DONE,
                        Ordering::AcqRel,
                        Ordering::Relaxed,
                    )
                    .is_ok()
                {
                    break Removed::InUse;
                }
            }
            Err(_) => return None,
        }
    };
    table().states.retain(|_, (owner, _)| *owner != h);
    Some(removed)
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
    let serial = t.next_state_serial;
    if serial > SERIAL_MASK {
        return None; // 2^48 handles handed out: refuse rather than reuse one
    }
    t.next_state_serial += 1;
    let h = handle_from(STATE_KIND, serial)?;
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
    (t.live_instances, t.states.len())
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

    /// fmi2FreeInstance from inside a call on the instance (its own logger callback):
    /// the handle is unknown at once, the running call keeps its instance to the end,
    /// and the slot then holds nothing under the old handle.
    #[test]
    fn freeing_during_a_call_defers_the_drop() {
        let i = new_instance();
        let inner = with_instance(i, |inst| {
            let removed = remove_instance(i);
            assert!(matches!(removed, Some(Removed::InUse)));
            assert_eq!(with_instance(i, |_| ()), Err(Lookup::Unknown));
            assert!(remove_instance(i).is_none(), "second free is a no-op");
            // The running call still has its instance.
            inst.slave_state.time
        });
        assert_eq!(inner, Ok(0.0));
        assert_eq!(with_instance(i, |_| ()), Err(Lookup::Unknown));
        assert!(remove_instance(i).is_none());
    }

    /// A freed slot is reused under a new generation: the old handle stays unknown and
    /// the new one reaches the new instance, also when a call panics (the claim is
    /// given back while unwinding).
    #[test]
    fn slots_are_reused_under_new_handles() {
        let a = new_instance();
        let caught = std::panic::catch_unwind(|| with_instance(a, |_| panic!("in a call")));
        assert!(caught.is_err());
        assert_eq!(with_instance(a, |_| 7), Ok(7), "released after the panic");
        assert!(matches!(remove_instance(a), Some(Removed::Idle(_))));
        let handles: Vec<Handle> = (0..8).map(|_| new_instance()).collect();
        for &h in &handles {
            assert_ne!(h, a);
            assert_eq!(with_instance(h, |_| h), Ok(h));
        }
        assert_eq!(with_instance(a, |_| ()), Err(Lookup::Unknown));
        for h in handles {
            assert!(remove_instance(h).is_some());
        }
    }

    /// Values of the instance kind that were never handed out are unknown: generation
    /// 0, slots never allocated, generations not yet reached.
    #[test]
    fn forged_instance_handles_are_unknown() {
        let kind = (INSTANCE_KIND as usize) << KIND_SHIFT;
        let live = new_instance();
        let slot = live & (SLOTS - 1);
        for forged in [
            kind,
            kind | slot,
            kind | (SLOTS - 1) | (1 << SLOT_BITS),
            live + (1000 << SLOT_BITS),
        ] {
            assert_eq!(with_instance(forged, |_| ()), Err(Lookup::Unknown));
            assert!(remove_instance(forged).is_none());
        }
        assert!(remove_instance(live).is_some());
    }

    /// Threads hammering one instance: each call that is let in has it to itself (a
    /// non-atomic read-modify-write of its time loses no update), the others are Busy;
    /// meanwhile other threads create, use and free their own instances.
    #[test]
    fn claims_are_exclusive_across_threads() {
        let shared = new_instance();
        let admitted: usize = std::thread::scope(|scope| {
            let workers: Vec<_> = (0..4)
                .map(|_| {
                    scope.spawn(move || {
                        let mut admitted = 0;
                        for _ in 0..20_000 {
                            let r = with_instance(shared, |inst| {
                                let t = inst.slave_state.time;
                                std::hint::black_box(&t);
                                inst.slave_state.time = t + 1.0;
                            });
                            match r {
                                Ok(()) => admitted += 1,
                                Err(e) => assert_eq!(e, Lookup::Busy),
                            }
                        }
                        admitted
                    })
                })
                .collect();
            let churn = scope.spawn(|| {
                for _ in 0..2_000 {
                    let h = new_instance();
                    assert_eq!(with_instance(h, |_| h), Ok(h));
                    assert!(remove_instance(h).is_some());
                    assert_eq!(with_instance(h, |_| ()), Err(Lookup::Unknown));
                }
            });
            churn.join().expect("churn thread");
            workers.into_iter().map(|w| w.join().expect("worker")).sum()
        });
        let time = with_instance(shared, |inst| inst.slave_state.time).expect("live");
        assert_eq!(time, admitted as f64);
        assert!(admitted > 0);
        assert!(remove_instance(shared).is_some());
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
