//! Test support shared by SPIN's crates.
//!
//! [`CountingAllocator`] proves "no heap allocation per step": install it as the global
//! allocator of a test binary, then measure a closure with [`allocations_during`]. Only
//! allocations of the calling thread count, so tests running in parallel do not disturb it.
//!
//! ```text
//! #[global_allocator]
//! static GLOBAL: spin_testkit::CountingAllocator = spin_testkit::CountingAllocator;
//! assert_eq!(spin_testkit::allocations_during(|| kernel()), 0);
//! ```

#![warn(missing_docs)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    static WATCHED: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<usize> = const { Cell::new(0) };
}

/// The system allocator, counting the allocations and reallocations of watched threads.
pub struct CountingAllocator;

fn count() {
    // `try_with`: during thread teardown the thread-locals may be gone; nothing to count then.
    let _ = WATCHED.try_with(|w| {
        if w.get() {
            let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        }
    });
}

unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Runs `f` and returns how many heap allocations this thread made meanwhile (requires
/// [`CountingAllocator`] as the global allocator; panics if it is not, rather than report a
/// false zero).
pub fn allocations_during(f: impl FnOnce()) -> usize {
    WATCHED.with(|w| w.set(true));
    let before = COUNT.with(|c| c.get());
    f();
    let after = COUNT.with(|c| c.get());
    // Check that the counter is live: one known allocation must register.
    drop(std::hint::black_box(Vec::<u8>::with_capacity(8)));
    let probe = COUNT.with(|c| c.get());
    WATCHED.with(|w| w.set(false));
    assert!(
        probe > after,
        "allocations_during needs #[global_allocator] CountingAllocator in this test binary"
    );
    after - before
}
