//! Declared lengths, shapes and element counts are never allocated on trust: the largest
//! single allocation while reading each hostile input stays small. One test in this binary,
//! so no other test's allocations land in the count.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use common::fixture;
use egomocap_pickle::{from_slice, torch};

/// The system allocator, recording the largest single request.
struct Largest;

static LARGEST: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Largest {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator that made it.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LARGEST.fetch_max(new_size, Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator that made it.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Largest = Largest;

/// The largest allocation `f` makes.
fn largest_allocation(f: impl FnOnce()) -> usize {
    LARGEST.store(0, Ordering::Relaxed);
    f();
    LARGEST.load(Ordering::Relaxed)
}

const SMALL: usize = 1 << 20;

#[test]
fn hostile_lengths_shapes_and_counts_allocate_nothing_large() {
    // The counter itself works: a 4 MiB buffer is seen.
    assert!(largest_allocation(|| drop(std::hint::black_box(vec![0u8; 4 << 20]))) >= 4 << 20);

    let huge = 1u64 << 40;
    for op in [0x8eu8, 0x8d, 0x96, 0x95] {
        let bytes = [&b"\x80\x05"[..], &[op], &huge.to_le_bytes(), b"abc."].concat();
        let n = largest_allocation(|| assert!(from_slice(&bytes).is_err()));
        assert!(n < SMALL, "opcode 0x{op:02x}: {n} bytes");
    }
    // A memo index of 4 billion is a key, not a table size.
    let n = largest_allocation(|| {
        assert!(from_slice(b"\x80\x02]r\xff\xff\xff\xffj\xff\xff\xff\xff.").is_ok())
    });
    assert!(n < SMALL, "memo: {n} bytes");

    let bytes = std::fs::read(fixture("bad_array_huge_shape.pkl")).unwrap();
    let n = largest_allocation(|| assert!(from_slice(&bytes).is_err()));
    assert!(n < SMALL, "numpy shape (2^40, 2^40): {n} bytes");

    for name in ["bad_numel_huge.pth", "bad_view_expanded.pth"] {
        let bytes = std::fs::read(fixture(name)).unwrap();
        let n = largest_allocation(|| assert!(torch::from_slice(&bytes).is_err()));
        assert!(n < SMALL, "{name}: {n} bytes");
    }
}
