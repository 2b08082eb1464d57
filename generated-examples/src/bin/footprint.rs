//! Bytes of heap each solver takes when it is created (and keeps: the
//! steps allocate nothing), for the thesis's problems and the smallest
//! gallery ones. The solvers are `f64` throughout; the numbers are what a
//! controller's allocator, or a `no_std` build's static heap, must hold.

use generated_examples::models::gallery::{Cstr, Obstacle};
use generated_examples::models::relative::{input_weights, measurement_weights};
use generated_examples::models::{AerialMpcS1, GroundMhe30, GroundMpcS3, RelativeMhe30};
use ocp_runtime::{Ekf, Mhe, MheSettings, OcpModel, RtiSolver, SolverError, SolverSettings};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The system allocator, counting the bytes and blocks in use and the
/// allocations made (a reallocation is one more: it allocates anew).
struct Counting;

static IN_USE: AtomicUsize = AtomicUsize::new(0);
static BLOCKS: AtomicUsize = AtomicUsize::new(0);
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        IN_USE.fetch_add(layout.size(), Ordering::Relaxed);
        BLOCKS.fetch_add(1, Ordering::Relaxed);
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: the caller's contract is passed on.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        IN_USE.fetch_sub(layout.size(), Ordering::Relaxed);
        BLOCKS.fetch_sub(1, Ordering::Relaxed);
        // SAFETY: `ptr` came from `alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// What `make`'s value holds once made, and what making it took.
struct Held {
    bytes: usize,
    blocks: usize,
    allocations: usize,
}

/// `make`'s value and what it holds.
fn held<T>(make: impl FnOnce() -> Result<T, SolverError>) -> Result<(T, Held), SolverError> {
    let now = || (IN_USE.load(Ordering::SeqCst), BLOCKS.load(Ordering::SeqCst), ALLOCATIONS.load(Ordering::SeqCst));
    let before = now();
    let value = make()?;
    let after = now();
    Ok((value, Held { bytes: after.0 - before.0, blocks: after.1 - before.1, allocations: after.2 - before.2 }))
}

fn row<M: OcpModel, T>(what: &str, make: impl FnOnce() -> Result<T, SolverError>) -> Result<(), SolverError> {
    let (solver, h) = held(make)?;
    let n = M::HORIZON;
    let per_stage = h.bytes as f64 / (n + 1) as f64 / 1024.0;
    println!("| {what} | {}/{}/{n} | {} | {per_stage:.1} | {} | {} |", M::NX, M::NU, h.bytes, h.blocks, h.allocations);
    drop(solver);
    Ok(())
}

fn main() -> Result<(), SolverError> {
    let mpc = || SolverSettings::default();
    println!("| solver | nx/nu/N | bytes | KiB per stage | blocks held | allocations made |");
    println!("|---|---|---|---|---|---|");
    row::<AerialMpcS1, _>("S1 MPC, `AerialMpcS1` (3 robots)", || RtiSolver::<AerialMpcS1>::new(mpc()))?;
    let (wy, wu) = (measurement_weights(0.0167, 0.0175), input_weights());
    row::<RelativeMhe30, _>("S1/S2 MHE, `RelativeMhe30` (one robot)", || Mhe::<RelativeMhe30>::new(MheSettings::default(), &wy, &wu))?;
    row::<RelativeMhe30, _>("S1/S2 EKF, `RelativeMhe30` (one robot)", || Ekf::<RelativeMhe30>::new(&[0.1; 6], &[0.0167, 0.0175, 0.0175]))?;
    row::<GroundMpcS3, _>("S3 MPC, `GroundMpcS3`", || RtiSolver::<GroundMpcS3>::new(mpc()))?;
    row::<GroundMhe30, _>("S3 MHE, `GroundMhe30`", || {
        Mhe::<GroundMhe30>::new(MheSettings::default(), &[1.0; GroundMhe30::NMEAS], &[1.0; GroundMhe30::NU])
    })?;
    row::<Cstr, _>("gallery, `Cstr` (the smallest)", || RtiSolver::<Cstr>::new(mpc()))?;
    row::<Obstacle, _>("gallery, `Obstacle`", || RtiSolver::<Obstacle>::new(mpc()))?;
    Ok(())
}
