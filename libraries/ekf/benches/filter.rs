//! Development benches of the filter's hot paths (divan): `cargo bench -p kalmap-ekf`.
//! `kalmap bench ekf` is the figure of record (it also times the memory floor and the dense
//! update in the same process); these are for quick before/after comparisons while coding.

use kalmap_ekf::Ekf;
use kalmap_ekf::bench_world::{filter_with, grid};
use kalmap_ekf::filter::Observation;
use kalmap_ekf::observation::RangeBearing;
use nalgebra::Vector2;

const LANDMARKS: &[usize] = &[100, 500, 1000];

fn main() {
    divan::main();
}

/// The observation of landmark `k` (by index) from the current pose, slightly off.
fn observation(ekf: &Ekf, landmarks: &[(u32, Vector2<f64>)], k: usize) -> Observation {
    let (id, p) = landmarks[k % landmarks.len()];
    let z = ekf
        .config()
        .sensor
        .predict(&ekf.state().pose(), &p)
        .map_or([5.0, 0.0], |o| [o.z[0], o.z[1]]);
    Observation {
        landmark_id: id,
        z: RangeBearing {
            range_m: z[0] + 0.01,
            bearing_rad: z[1] + 0.001,
        },
    }
}

#[divan::bench(args = LANDMARKS)]
fn predict(bencher: divan::Bencher, n: usize) {
    let mut ekf = filter_with(n);
    bencher.bench_local(|| ekf.predict(&Vector2::new(0.3, 0.02), 0.1));
}

#[divan::bench(args = LANDMARKS)]
fn update(bencher: divan::Bencher, n: usize) {
    let landmarks = grid(n);
    let mut ekf = filter_with(n);
    let mut k = 0;
    bencher.bench_local(|| {
        let o = observation(&ekf, &landmarks, k);
        k += 1;
        ekf.update(&o)
    });
}

#[divan::bench(args = LANDMARKS)]
fn batch10(bencher: divan::Bencher, n: usize) {
    let landmarks = grid(n);
    let mut ekf = filter_with(n);
    let mut k = 0;
    bencher.bench_local(|| {
        let scan: Vec<_> = (0..10)
            .map(|i| observation(&ekf, &landmarks, k + i))
            .collect();
        k += 10;
        ekf.update_batch(&scan)
    });
}
