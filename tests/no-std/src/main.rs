#![no_std]
#![no_main]
//! [`ocp_no_std::run`] in a binary without `std`: its own panic handler, a
//! heap over a static array, output through the C library's `write`. It
//! prints each step's record, the bytes the solvers took, and whether the
//! steps allocated (they must not); it exits 1 on a solver error or an
//! allocation after creation.

use core::alloc::{GlobalAlloc, Layout};
use core::fmt::Write;
use core::sync::atomic::{AtomicUsize, Ordering};
use core::time::Duration;
use linked_list_allocator::LockedHeap;

/// Heap bytes: the loop's solvers take about a tenth of it.
const HEAP_BYTES: usize = 1 << 20;

/// The heap, with a count of allocations and of bytes in use.
struct CountingHeap {
    heap: LockedHeap,
    allocations: AtomicUsize,
    in_use: AtomicUsize,
    peak: AtomicUsize,
}

unsafe impl GlobalAlloc for CountingHeap {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        self.allocations.fetch_add(1, Ordering::Relaxed);
        let now = self.in_use.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
        self.peak.fetch_max(now, Ordering::Relaxed);
        // SAFETY: the caller's contract is passed on unchanged.
        unsafe { self.heap.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        self.in_use.fetch_sub(layout.size(), Ordering::Relaxed);
        // SAFETY: `ptr` came from `alloc` with this layout.
        unsafe { self.heap.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static HEAP: CountingHeap =
    CountingHeap { heap: LockedHeap::empty(), allocations: AtomicUsize::new(0), in_use: AtomicUsize::new(0), peak: AtomicUsize::new(0) };

static mut HEAP_SPACE: [u8; HEAP_BYTES] = [0; HEAP_BYTES];

// rustc links no C library without std (`-nodefaultlibs`): name it.
#[link(name = "c")]
extern "C" {
    fn write(fd: i32, buf: *const u8, count: usize) -> isize;
    fn abort() -> !;
    fn clock_gettime(clock: i32, time: *mut Timespec) -> i32;
}

#[repr(C)]
struct Timespec {
    seconds: i64,
    nanoseconds: i64,
}

/// The solver's clock: the C library's monotonic one, as a controller
/// would hand it a hardware timer.
fn monotonic() -> Duration {
    const CLOCK_MONOTONIC: i32 = 1;
    let mut t = Timespec { seconds: 0, nanoseconds: 0 };
    // SAFETY: `t` is a valid `struct timespec` to write to.
    unsafe { clock_gettime(CLOCK_MONOTONIC, &mut t) };
    Duration::new(t.seconds as u64, t.nanoseconds as u32)
}

/// The host's prebuilt `compiler_builtins` was compiled to unwind and names
/// this symbol; with `panic = "abort"` nothing calls it.
#[no_mangle]
extern "C" fn rust_eh_personality() {}

/// Standard output through the C library: all a hosted `no_std` binary has.
struct Stdout;

impl Write for Stdout {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        let mut bytes = s.as_bytes();
        while !bytes.is_empty() {
            // SAFETY: `bytes` is a live slice of `bytes.len()` bytes.
            let n = unsafe { write(1, bytes.as_ptr(), bytes.len()) };
            if n <= 0 {
                return Err(core::fmt::Error);
            }
            bytes = &bytes[n as usize..];
        }
        Ok(())
    }
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    let _ = writeln!(Stdout, "panic: {info}");
    // SAFETY: the C library's abort takes no arguments and does not return.
    unsafe { abort() }
}

#[no_mangle]
extern "C" fn main(_argc: i32, _argv: *const *const u8) -> i32 {
    // SAFETY: the one reference to the heap's space, taken once, before any allocation.
    unsafe { HEAP.heap.lock().init(core::ptr::addr_of_mut!(HEAP_SPACE).cast(), HEAP_BYTES) };
    let mut out = Stdout;
    let mut solvers = match ocp_no_std::Loop::new() {
        Ok(l) => l,
        Err(e) => {
            let _ = writeln!(out, "error: {e}");
            return 1;
        }
    };
    solvers.set_clock(Some(monotonic));
    let created = HEAP.allocations.load(Ordering::Relaxed);
    let bytes = HEAP.in_use.load(Ordering::Relaxed);
    let mut mpc_times = [Duration::ZERO; ocp_no_std::STEPS];
    for (k, time) in mpc_times.iter_mut().enumerate() {
        match solvers.step(k) {
            Ok(r) => {
                let t = solvers.timings();
                *time = t.preparation + t.feedback;
                let _ = writeln!(out, "{}", ocp_no_std::Line(k, &r));
            }
            Err(e) => {
                let _ = writeln!(out, "error at step {k}: {e}");
                return 1;
            }
        }
    }
    let after = HEAP.allocations.load(Ordering::Relaxed) - created;
    mpc_times.sort_unstable();
    let median = mpc_times[mpc_times.len() / 2].as_secs_f64() * 1e6;
    let _ = writeln!(
        out,
        "MPC step (preparation + feedback) median {median:.1} us; solver bytes {bytes} in {created} allocations; peak heap {}; allocations in the steps {after}",
        HEAP.peak.load(Ordering::Relaxed)
    );
    i32::from(after != 0)
}
