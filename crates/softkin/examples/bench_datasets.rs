//! Writes the fit benchmark's shapes (`benches/shapes.rs`) as NPZ datasets, for the Python
//! package's benchmark to fit the very samples criterion fits:
//!
//! `cargo run --release -p softkin --example bench_datasets -- OUT_DIR` → `OUT_DIR/batch.npz`
//! (the 10 000-sample batch) and `OUT_DIR/one.npz` (the one-sample bench's shape).

#[path = "../benches/shapes.rs"]
mod shapes;

use softkin::Dataset;

fn main() {
    let dir = std::path::PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| ".".into()));
    for (name, samples) in [
        ("batch.npz", shapes::batch()),
        ("one.npz", vec![shapes::one()]),
    ] {
        let d = Dataset {
            source:
                serde_json::json!({"kind": "bench", "shapes": "crates/softkin/benches/shapes.rs"})
                    .into(),
            samples,
            failed: Vec::new(),
        };
        let bytes = d.to_npz_bytes().expect("the shapes form one array");
        let path = dir.join(name);
        softkin::files::write_atomic(&path, &bytes).expect("write the dataset");
        println!("{}: {} samples", path.display(), d.samples.len());
    }
}
