//! The forward function allocates nothing per call (counted by a global allocator, on the
//! calling thread).

use softkin::Model;
use softkin_learn::{fit, TrainParams, TrainingSet};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Whether this thread's allocations are counted: the predictions' thread only, not the
    /// threads training leaves ending (a const-initialised `Cell` has no destructor, so reading
    /// it allocates nothing, even while a thread ends).
    static COUNTED: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if COUNTED.try_with(Cell::get).unwrap_or(false) {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
    }
}

unsafe impl GlobalAlloc for Counting {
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

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn predict_allocates_nothing() {
    // A hermite-shaped model (3 → 64 → 64 → 8) on synthetic targets: the allocation behaviour
    // does not depend on what was learned. Plain-regression targets decoded as hermite would
    // need a representation, so train a raw model and also a hermite one via its metadata.
    let x: Vec<Vec<f64>> = (0..64)
        .map(|i| vec![i as f64, (i % 7) as f64, (i % 3) as f64])
        .collect();
    let y: Vec<Vec<f64>> = x
        .iter()
        .map(|x| vec![0.01 * x[0], 0.0, 0.1, 0.1, 0.0, 1.0, -2.0, -2.1])
        .collect();
    let set = TrainingSet::new(&x, &y).unwrap();
    let raw = fit(
        &set,
        &TrainParams {
            epochs: 2,
            ..TrainParams::default()
        },
    )
    .unwrap();
    let mut meta = raw.metadata().clone();
    meta.representation = Some(Model::Hermite);
    let model = softkin_learn::TrainedModel::from_parts(meta, raw.layers().to_vec()).unwrap();

    let mut p = model.predictor();
    let inputs = [3.0, 2.0, 1.0];
    p.predict(&inputs).unwrap(); // warm up
    COUNTED.with(|c| c.set(true));
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let mut sum = 0.0;
    for i in 0..1000 {
        let c = p
            .predict(&[inputs[0] + i as f64 * 1e-3, inputs[1], inputs[2]])
            .unwrap();
        sum += p.predict_raw(&inputs).unwrap()[0];
        if let softkin::Configuration::Hermite(h) = c {
            sum += h.m0();
        }
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert!(sum.is_finite());
    assert_eq!(after - before, 0, "allocations in 1000 predictions");
    // The Jacobian (what inverse kinematics runs) allocates nothing either.
    let mut jacobian = vec![0.0; p.input_len() * p.output_len()];
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    for i in 0..1000 {
        let x = [inputs[0] + i as f64 * 1e-3, inputs[1], inputs[2]];
        sum += p.predict_raw_with_jacobian(&x, &mut jacobian).unwrap()[0] + jacobian[5];
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert!(sum.is_finite());
    assert_eq!(after - before, 0, "allocations in 1000 Jacobians");
}
