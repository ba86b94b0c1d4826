//! Decoding and replay allocate nothing per frame: a counting global
//! allocator watches many cycles of candump polling plus decoding after
//! start-up (map built, buffers allocated, log loaded).
//!
//! Only the test thread's allocations count: libtest's main thread records the running test
//! in a `HashMap` after spawning its thread, and on a loaded machine that insert (148 bytes)
//! can land inside the measured cycles; it is not the code under test.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::io::Cursor;
use std::sync::atomic::{AtomicU64, Ordering};

use shieldpose_adapters::layout::default_map;
use shieldpose_adapters::{CandumpOptions, CandumpSource, DecodeCounters, Pace, ReceivedFrame, SignalBuffer, Source};

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    /// Set on the test thread while it measures (a `const` `Cell`: no allocation, no destructor,
    /// so the allocator may read it).
    static MEASURING: Cell<bool> = const { Cell::new(false) };
}

/// Counts one allocation if the calling thread is measuring.
fn count_if_measuring() {
    if MEASURING.with(Cell::get) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

// SAFETY: forwards to the system allocator unchanged, only counting calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_if_measuring();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_if_measuring();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn polling_and_decoding_do_not_allocate() {
    // A log of every default-layout frame of 64 supports, good and bad
    // values, a malformed line and an error frame.
    let mut log = String::new();
    for node in 1..=64_u32 {
        let t = f64::from(node) * 0.001;
        log += &format!("(1700000000.{:06}) can0 {:03X}#40420F0080841E00\n", (t * 1e6) as u32, 0x180 + node);
        log += &format!("(1700000000.{:06}) can0 {:03X}#FFFFFFFF80841E00\n", (t * 1e6) as u32, 0x280 + node);
        log += &format!("(1700000000.{:06}) can0 {:03X}#300C350C00001027\n", (t * 1e6) as u32, 0x380 + node);
    }
    log += "(1700000001.000000) can0 not-a-frame\n";
    log += "(1700000001.000000) can0 20000004#0008000000000000\n";
    log += "(1700000001.000000) can0 7FF#00\n";

    let map = default_map();
    let options = CandumpOptions { pace: Pace::AsFastAsPossible, looping: true, ..CandumpOptions::default() };
    let mut source = CandumpSource::from_reader(Cursor::new(log.into_bytes()), "log", options);
    let mut frames = [ReceivedFrame::EMPTY; 64];
    let mut signals = SignalBuffer::new();
    let mut counters = DecodeCounters::default();
    // Warm up: the first pass through the log and the first rewind.
    for _ in 0..8 {
        let count = source.poll(&mut frames).unwrap();
        for received in &frames[..count] {
            let _ = map.decode_counted(&received.frame, &mut signals, &mut counters);
        }
    }

    let before = ALLOCATIONS.load(Ordering::Relaxed);
    MEASURING.with(|m| m.set(true));
    let mut decoded_signals = 0_usize;
    for _cycle in 0..2_000 {
        let count = source.poll(&mut frames).unwrap();
        for received in &frames[..count] {
            if let Ok(decoded) = map.decode_counted(&received.frame, &mut signals, &mut counters) {
                decoded_signals += decoded.signals.len();
            }
        }
    }
    MEASURING.with(|m| m.set(false));
    let allocations = ALLOCATIONS.load(Ordering::Relaxed) - before;
    assert_eq!(allocations, 0, "allocations during 2000 poll+decode cycles");
    assert!(decoded_signals > 100_000, "{decoded_signals}");
    assert!(counters.total_rejected() > 1_000);
    assert!(source.stats().malformed > 100);
}
