//! Unknown association on `sim:loop` with clutter (2 per scan, Poisson), 10 % missed
//! detections and hidden ids, over 20 seeds: JCBB's pooled precision and recall, and no
//! spurious or duplicate landmark in the final map of any seed (nn is printed beside it).

use kalmap_cli::sim_eval::{EvalOptions, run};
use kalmap_ekf::{AssociationMethod, Mode};
use kalmap_sim::Scenario;

#[test]
fn jcbb_precision_and_recall_in_clutter() {
    let mut scenario = Scenario::builtin("loop").expect("built-in");
    scenario.sensor.clutter_per_scan = 2.0;
    scenario.sensor.miss_probability = 0.1;
    scenario.sensor.hide_ids = true;
    for method in [AssociationMethod::Jcbb, AssociationMethod::NearestNeighbor] {
        let (mut true_matches, mut false_matches, mut missed) = (0, 0, 0);
        let (mut spurious, mut duplicates, mut bad_seeds) = (0, 0, Vec::new());
        for seed in 0..20 {
            let options = EvalOptions {
                association: scenario.association_config(method),
                scenario: scenario.clone(),
                mode: Mode::Slam,
                seed,
                prior: None,
                map: None,
            };
            let a = run(&options)
                .expect("run")
                .report
                .association
                .expect("simulated truth");
            true_matches += a.true_matches;
            false_matches += a.false_matches;
            missed += a.missed_matches;
            spurious += a.spurious_landmarks;
            duplicates += a.duplicate_landmarks;
            if a.spurious_landmarks + a.duplicate_landmarks > 0 {
                bad_seeds.push(seed);
            }
        }
        let precision = true_matches as f64 / (true_matches + false_matches) as f64;
        let recall = true_matches as f64 / (true_matches + missed) as f64;
        eprintln!(
            "{method}: precision {precision:.4}, recall {recall:.4}, spurious {spurious}, duplicates {duplicates} over 20 seeds (seeds with either: {bad_seeds:?})"
        );
        if method == AssociationMethod::Jcbb {
            assert!(precision >= 0.99, "jcbb precision {precision}");
            assert!(recall >= 0.95, "jcbb recall {recall}");
            assert!(
                bad_seeds.is_empty(),
                "jcbb: {spurious} spurious and {duplicates} duplicate landmarks in seeds {bad_seeds:?}"
            );
        }
    }
}
