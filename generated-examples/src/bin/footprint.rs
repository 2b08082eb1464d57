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

/// The system allocator, counting the bytes in use and the allocations.
struct Counting;

static IN_USE: AtomicUsize = AtomicUsize::new(0);
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        IN_USE.fetch_add(layout.size(), Ordering::Relaxed);
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: the caller's contract is passed on.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        IN_USE.fetch_sub(layout.size(), Ordering::Relaxed);
        // SAFETY: `ptr` came from `alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// The bytes and allocations `make`'s value holds once made.
fn held<T>(make: impl FnOnce() -> Result<T, SolverError>) -> Result<(T, usize, usize), SolverError> {
    let (bytes, count) = (IN_USE.load(Ordering::SeqCst), ALLOCATIONS.load(Ordering::SeqCst));
    let value = make()?;
    Ok((value, IN_USE.load(Ordering::SeqCst) - bytes, ALLOCATIONS.load(Ordering::SeqCst) - count))
}

fn row<M: OcpModel, T>(what: &str, make: impl FnOnce() -> Result<T, SolverError>) -> Result<(), SolverError> {
    let (solver, bytes, count) = held(make)?;
    let n = M::HORIZON;
    println!("| {what} | {}/{}/{n} | {} | {:.1} | {count} |", M::NX, M::NU, bytes, bytes as f64 / (n + 1) as f64 / 1024.0,);
    drop(solver);
    Ok(())
}

fn main() -> Result<(), SolverError> {
    let mpc = || SolverSettings::default();
    println!("| solver | nx/nu/N | bytes | KiB per stage | allocations |");
    println!("|---|---|---|---|---|");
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
