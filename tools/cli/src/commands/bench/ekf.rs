//! `kalmap bench ekf` and `kalmap bench association`: in-process timings of the filter at
//! growing map sizes. Medians of repeated measurements; figures, not assertions.
//!
//! The floor is one rank-1 pass over a full N × N matrix, the least any update of a dense
//! covariance must stream. The filter stores only P's lower triangle, so its update touches
//! half as many elements: `update_over_floor` near 0.5 means the update runs at the floor's
//! memory bandwidth. Every repetition times each operation once, interleaved, so load from
//! other processes hits the update and the floor alike.

use super::median;
use anyhow::Result;
use kalmap_ekf::bench_world::{filter_with, grid};
use kalmap_ekf::filter::Observation;
use kalmap_ekf::observation::RangeBearing;
use kalmap_ekf::{AssociationConfig, AssociationMethod, Ekf, UNKNOWN_ID};
use nalgebra::{DMatrix, Vector2};
use std::time::Instant;

#[derive(Debug, clap::Args)]
pub struct EkfBenchArgs {
    /// Landmark counts to measure.
    #[arg(long, value_delimiter = ',', default_value = "50,200,500,1000,2000")]
    pub landmarks: Vec<usize>,
    /// Skip the textbook dense update above this many landmarks (it is O(N³)).
    #[arg(long, default_value_t = 1000)]
    pub dense_up_to: usize,
    /// Print one JSON object per landmark count.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, clap::Args)]
pub struct AssociationBenchArgs {
    /// Landmark counts to measure.
    #[arg(long, value_delimiter = ',', default_value = "10,100,1000")]
    pub landmarks: Vec<usize>,
    /// Observations per scan.
    #[arg(long, default_value_t = 10)]
    pub observations: usize,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, serde::Serialize)]
struct EkfFigures {
    landmarks: usize,
    predict_us: f64,
    update_us: f64,
    batch10_us: f64,
    /// The same 10 observations as ten sequential updates (`update_scan`'s default).
    sequential10_us: f64,
    init_us: f64,
    floor_us: f64,
    update_over_floor: f64,
    dense_us: Option<f64>,
    dense_over_update: Option<f64>,
}

fn time_us(mut f: impl FnMut()) -> f64 {
    let t = Instant::now();
    f();
    t.elapsed().as_secs_f64() * 1e6
}

fn observation_of(ekf: &Ekf, id: u32, p: &Vector2<f64>, noise: f64) -> Observation {
    let pred = ekf
        .config()
        .sensor
        .predict(&ekf.state().pose(), p)
        .map_or([5.0, 0.0], |o| [o.z[0], o.z[1]]);
    Observation {
        landmark_id: id,
        z: RangeBearing {
            range_m: pred[0] + noise,
            bearing_rad: pred[1] + 0.1 * noise,
        },
    }
}

/// The textbook update: `K = P Hᵀ S⁻¹`, `P = (I − K H) P` with a full H.
fn dense_update(p: &DMatrix<f64>) -> f64 {
    let n = p.nrows();
    let mut h = DMatrix::zeros(2, n);
    h[(0, 0)] = -0.7;
    h[(0, 1)] = -0.7;
    h[(1, 2)] = -1.0;
    h[(0, 3)] = 0.7;
    h[(1, 4)] = 0.2;
    let r = DMatrix::from_diagonal_element(2, 2, 0.01);
    time_us(|| {
        let s = &h * p * h.transpose() + &r;
        let Some(s_inv) = s.try_inverse() else { return };
        let k = p * h.transpose() * s_inv;
        let updated = (DMatrix::identity(n, n) - &k * &h) * p;
        std::hint::black_box(updated);
    })
}

/// `P[i][j] -= u[i]·v[j]` over a full column-major N × N matrix: the floor.
fn floor_pass(p: &mut [f64], u: &[f64], v: &[f64]) {
    for (column, vj) in p.chunks_exact_mut(u.len()).zip(v) {
        for (x, ui) in column.iter_mut().zip(u) {
            *x -= ui * vj;
        }
    }
    std::hint::black_box(p);
}

fn ekf_figures(n: usize, dense_up_to: usize) -> EkfFigures {
    let landmarks = grid(n);
    let mut ekf = filter_with(n);
    // Initialisation within the reserved capacity (as a filter sized for its map runs).
    ekf.reserve_landmarks(n + 32);
    let reps = if n >= 1000 { 15 } else { 31 };
    let scan_of = |ekf: &Ekf, k: usize| -> Vec<Observation> {
        (0..10)
            .map(|i| landmarks[(k * 10 + i) % n])
            .map(|(id, p)| observation_of(ekf, id, &p, 0.01))
            .collect()
    };
    // The floor runs on a full N × N matrix of its own, the same size as P.
    let dim = ekf.state().dim();
    let mut floor_matrix = ekf.state().cov().to_dense();
    let u: Vec<f64> = (0..dim).map(|i| 1e-9 * i as f64).collect();
    let v: Vec<f64> = (0..dim).map(|i| 1e-9 * (dim - i) as f64).collect();
    // Each repetition times every operation once, so a change in machine load hits the
    // update and the floor alike.
    let (mut predict, mut update, mut batch, mut floor, mut init) =
        (vec![], vec![], vec![], vec![], vec![]);
    for k in 0..reps {
        predict.push(time_us(|| ekf.predict(&Vector2::new(0.3, 0.02), 0.1)));
        floor.push(time_us(|| floor_pass(floor_matrix.as_mut_slice(), &u, &v)));
        let (id, p) = landmarks[k % n];
        let o = observation_of(&ekf, id, &p, 0.01);
        update.push(time_us(|| {
            ekf.update(&o);
        }));
        let scan = scan_of(&ekf, k);
        batch.push(time_us(|| {
            ekf.update_batch(&scan);
        }));
        let o = Observation {
            landmark_id: 10_000_000 + k as u32,
            z: RangeBearing {
                range_m: 4.0,
                bearing_rad: 0.3,
            },
        };
        init.push(time_us(|| {
            ekf.update(&o);
        }));
    }
    let sequential10_us = median(
        (0..if n >= 1000 { 3 } else { 7 })
            .map(|k| {
                let scan = scan_of(&ekf, k + reps);
                time_us(|| {
                    ekf.update_scan(&scan);
                })
            })
            .collect(),
    );
    let dense_us =
        (n <= dense_up_to).then(|| median((0..3).map(|_| dense_update(&floor_matrix)).collect()));
    let (update_us, floor_us) = (median(update), median(floor));
    EkfFigures {
        landmarks: n,
        predict_us: median(predict),
        update_us,
        batch10_us: median(batch),
        sequential10_us,
        init_us: median(init),
        floor_us,
        update_over_floor: update_us / floor_us,
        dense_over_update: dense_us.map(|d| d / update_us),
        dense_us,
    }
}

pub fn ekf(args: EkfBenchArgs) -> Result<()> {
    for &n in &args.landmarks {
        let f = ekf_figures(n.max(1), args.dense_up_to);
        if args.json {
            println!("{}", serde_json::to_string(&f)?);
        } else {
            println!(
                "{:>5} landmarks: predict {:8.1} µs  update {:9.1} µs  batch10 {:9.1} µs (sequential {:9.1})  init {:9.1} µs  floor {:9.1} µs  update/floor {:5.2}  dense {}",
                f.landmarks,
                f.predict_us,
                f.update_us,
                f.batch10_us,
                f.sequential10_us,
                f.init_us,
                f.floor_us,
                f.update_over_floor,
                f.dense_us.map_or("-".to_owned(), |d| format!(
                    "{d:.0} µs ({:.0}× update)",
                    d / f.update_us
                ))
            );
        }
    }
    Ok(())
}

#[derive(Debug, serde::Serialize)]
struct AssociationFigures {
    landmarks: usize,
    observations: usize,
    method: &'static str,
    per_scan_us: f64,
}

pub fn association(args: AssociationBenchArgs) -> Result<()> {
    for &n in &args.landmarks {
        let landmarks = grid(n.max(1));
        for method in [AssociationMethod::NearestNeighbor, AssociationMethod::Jcbb] {
            let mut ekf = filter_with(n.max(1));
            ekf.set_association(AssociationConfig {
                provisional: Default::default(),
                ..AssociationConfig::with_method(method)
            });
            let per_scan_us = median(
                (0..15)
                    .map(|k| {
                        let scan: Vec<Observation> = (0..args.observations)
                            .map(|i| landmarks[(k * 7 + i * 13) % landmarks.len()])
                            .map(|(_, p)| Observation {
                                landmark_id: UNKNOWN_ID,
                                ..observation_of(&ekf, 0, &p, 0.01)
                            })
                            .collect();
                        time_us(|| {
                            ekf.update_scan(&scan);
                        })
                    })
                    .collect(),
            );
            let f = AssociationFigures {
                landmarks: n,
                observations: args.observations,
                method: method.as_str(),
                per_scan_us,
            };
            if args.json {
                println!("{}", serde_json::to_string(&f)?);
            } else {
                println!(
                    "{:>5} landmarks, {} observations, {:>4}: {:10.1} µs per scan",
                    n, f.observations, f.method, per_scan_us
                );
            }
        }
    }
    Ok(())
}
