//! Localization is consistent: over 100 seeded Monte Carlo runs of 500 steps, the average pose
//! NEES lies inside the two-sided 95 % χ² band on at least 90 % of the steps.

use kalmap_cli::sim_eval::{EvalOptions, run};
use kalmap_ekf::{Mode, chi2};
use kalmap_sim::Scenario;

#[test]
fn localization_nees_stays_in_the_95_percent_band() {
    const RUNS: usize = 100;
    const STEPS: usize = 500;
    let mut scenario = Scenario::builtin("loop").expect("built-in");
    scenario.max_duration_s = STEPS as f64 * scenario.control_period_s;
    let mut nees_sum = vec![0.0; STEPS];
    for seed in 0..RUNS as u64 {
        let options = EvalOptions {
            scenario: scenario.clone(),
            mode: Mode::Localization,
            seed,
            prior: None,
            map: None,
            association: Default::default(),
        };
        let result = run(&options).expect("run");
        assert_eq!(result.steps.len(), STEPS);
        for (sum, step) in nees_sum.iter_mut().zip(&result.steps) {
            *sum += step.nees();
        }
    }
    let (low, high) = chi2::mean_band(0.95, 3.0, RUNS);
    let inside = nees_sum
        .iter()
        .filter(|s| (low..=high).contains(&(**s / RUNS as f64)))
        .count();
    let fraction = inside as f64 / STEPS as f64;
    let average = nees_sum.iter().sum::<f64>() / (RUNS * STEPS) as f64;
    if std::env::var_os("KALMAP_DUMP_NEES").is_some() {
        for (k, s) in nees_sum.iter().enumerate().step_by(10) {
            eprintln!("step {k} ANEES {:.3}", s / RUNS as f64);
        }
    }
    eprintln!(
        "localization ANEES {average:.3}; band [{low:.3}, {high:.3}]; {:.1} % of steps inside",
        100.0 * fraction
    );
    assert!(
        fraction >= 0.9,
        "only {:.1} % of steps inside the band",
        100.0 * fraction
    );
}
