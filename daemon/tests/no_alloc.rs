//! The cycle allocates nothing after start-up: a counting global allocator over 10 000 cycles of
//! the real cycle (looping candump source, engine, iceoryx2 publish and notify, statistics).
//!
//! One exception is iceoryx2's, not ours: its 0.10 publisher heap-allocates one small `Rc`
//! (48 bytes) per loaned sample and frees it at send (upstream: eclipse-iceoryx/iceoryx2#101,
//! "Introduce `Rc` with custom allocator", open). The test pins exactly that: every allocation in
//! the measured cycles has that size, and there is at most one per loaned sample. glibc serves
//! such a same-size allocate/free pair from its per-thread cache in constant time.
//!
//! Only the cycle's thread (the test thread, which runs every cycle) counts: libtest's main
//! thread records the running test in a `HashMap` after spawning the test's thread, and on a
//! loaded machine that insert can land inside the measured cycles (seen in the adapters' same
//! test); it is not the code under test, and no other thread runs the cycle.

use shieldpose_adapters::{CandumpOptions, CandumpSource, Pace, Source};
use shieldpose_config::DaemonConfig;
use shieldposed::run::{Daemon, SourceOpener};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

struct Counting;

thread_local! {
    /// Set on the test thread while it measures (a `const` `Cell`: no allocation, no destructor,
    /// so the allocator may read it).
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}
static ALLOCS: AtomicU64 = AtomicU64::new(0);
/// Counted allocations of any other size than iceoryx2's per-loan `Rc`.
static OTHER: AtomicU64 = AtomicU64::new(0);
/// Size of iceoryx2 0.10's per-loan `Rc<ChunkMutInnerSharedState>` allocation.
const ICEORYX2_LOAN_RC_BYTES: usize = 48;
/// `NO_ALLOC_TRACE=1`: print where the first counted allocation came from (a debugging aid).
static TRACE: AtomicBool = AtomicBool::new(false);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
            if layout.size() != ICEORYX2_LOAN_RC_BYTES {
                OTHER.fetch_add(1, Ordering::Relaxed);
            }
            if TRACE.load(Ordering::Relaxed) && COUNTING.with(|c| c.replace(false)) {
                eprintln!(
                    "first allocation ({} bytes):\n{}",
                    layout.size(),
                    std::backtrace::Backtrace::force_capture()
                );
            }
        }
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
            OTHER.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn ten_thousand_cycles_without_allocation() {
    // 64 supports, each cycle ~ one frame per support and kind (bounded by max_frames_per_cycle).
    let mut log = String::new();
    for k in 0..50 {
        let t = 1_700_000_000.0 + k as f64 * 0.01;
        for n in 1..=64u32 {
            let um = |v: f64| ((v * 1000.0) as u32).to_le_bytes();
            let s = 1700.0 + k as f64 + n as f64;
            let hex = |b: &[u8]| b.iter().map(|x| format!("{x:02X}")).collect::<String>();
            let l: Vec<u8> = um(s).iter().chain(um(s - 1.0).iter()).copied().collect();
            log.push_str(&format!("({t:.6}) can0 {:03X}#{}\n", 0x180 + n, hex(&l)));
            log.push_str(&format!("({t:.6}) can0 {:03X}#{}\n", 0x280 + n, hex(&l)));
            log.push_str(&format!("({t:.6}) can0 {:03X}#C409C409C409C409\n", 0x380 + n));
            if n % 16 == 0 {
                log.push_str(&format!("({t:.6}) can0 7FF#00\n")); // garbage, counted
            }
        }
    }
    let text = "[face]\nsupports = \"1-64\"\n[source]\nkind = \"socketcan\"\ninterface = \"unused0\"\n\
                [cycle]\nmax_frames_per_cycle = 196\nstats_interval_ms = 10\n";
    let cfg = DaemonConfig::from_toml_str(text, "no_alloc.toml", None).unwrap();
    let log: &'static str = Box::leak(log.into_boxed_str());
    let mut once = Some(());
    let opener: SourceOpener = Box::new(move || {
        once.take().expect("opened once");
        let opts = CandumpOptions { pace: Pace::AsFastAsPossible, looping: true, ..CandumpOptions::default() };
        Ok(Box::new(CandumpSource::from_reader(std::io::Cursor::new(log.as_bytes()), "mem", opts)) as Box<dyn Source>)
    });
    let instance = format!("noalloc{}", std::process::id());
    let mut d = Daemon::new(&cfg, opener, Some(&instance)).unwrap();
    for _ in 0..500 {
        d.cycle().unwrap();
    }
    let frames_before = d.engine().counters().frames;
    let stats_before = d.stats_samples();
    TRACE.store(std::env::var_os("NO_ALLOC_TRACE").is_some(), Ordering::SeqCst);
    COUNTING.with(|c| c.set(true));
    for _ in 0..10_000 {
        d.cycle().unwrap();
    }
    COUNTING.with(|c| c.set(false));
    let allocs = ALLOCS.load(Ordering::SeqCst);
    let frames = d.engine().counters().frames - frames_before;
    let solves = d.engine().counters().solves;
    assert!(frames > 1_000_000, "only {frames} frames in the measured cycles");
    assert!(solves > 500_000, "only {solves} solves");
    let loans = 10_000 + (d.stats_samples() - stats_before);
    let other = OTHER.load(Ordering::SeqCst);
    assert_eq!(other, 0, "{other} allocations of our own in 10 000 cycles ({frames} frames)");
    assert!(allocs <= loans, "{allocs} allocations for {loans} loaned samples");
    println!(
        "10 000 cycles, {frames} frames, {solves} solves: 0 own allocations, {allocs} iceoryx2 loan Rc for {loans} samples"
    );
}
