//! Batched height queries against the single ones, on the FFT sea: bit for bit the same
//! answers (height, residual, source, iterations, status), with both filters, on the storm
//! (the steepest shipped scene) and on that sea made choppy enough to fold (choppiness 4), for batch lengths
//! that leave lanes idle and that cross [`swell_shared::sea::state::WATER_BATCH`].

use swell_shared::sea::state::WATER_BATCH;
use swell_shared::surface::WaterSurface;
use swell_shared::{scene, Filter, HeightMethod, HeightQuery, QueryStatus, SeaState, WorldTime};

fn sea(name: &str, choppiness: Option<f64>) -> SeaState {
    let mut world = scene::load(format!("{}/../scenes/{name}.toml", env!("CARGO_MANIFEST_DIR"))).expect("scene").world;
    if let Some(c) = choppiness {
        world.choppiness = c;
    }
    SeaState::at(world, WorldTime::from_micros(1_000_000_123)).expect("valid")
}

#[test]
fn batched_queries_are_the_single_queries_bit_for_bit() {
    let key = |q: &HeightQuery| {
        (
            q.height_m.to_bits(),
            q.residual_m.to_bits(),
            q.source.map(f64::to_bits),
            q.iterations,
            q.evaluations,
            q.status,
        )
    };
    let n = WATER_BATCH + 45;
    let mut xs: Vec<f64> = (0..n).map(|i| (i as f64 * 7.31).sin() * 400.0 + i as f64 * 0.11).collect();
    let mut ys: Vec<f64> = (0..n).map(|i| (i as f64 * 3.97).cos() * 300.0 - i as f64 * 0.07).collect();
    (xs[5], ys[6], xs[7]) = (f64::NAN, f64::INFINITY, -1e12);
    for (name, chop) in [("storm", None), ("storm", Some(4.0))] {
        let mut sea = sea(name, chop);
        let (mut hard, mut failed) = (0, 0);
        for filter in [Filter::Bilinear, Filter::Bicubic] {
            sea.set_filter(filter);
            let blank = sea.height_at(0.0, 0.0, HeightMethod::robust());
            for len in [1, 8, 13, n] {
                let mut out = vec![blank; len];
                sea.height_queries(&xs[..len], &ys[..len], HeightMethod::robust(), &mut out);
                let mut heights = vec![0.0; len];
                sea.water_heights(&xs[..len], &ys[..len], &mut heights);
                for i in 0..len {
                    let want = sea.height_at(xs[i], ys[i], HeightMethod::robust());
                    assert_eq!(key(&out[i]), key(&want), "{name} {chop:?} {filter:?} point {i} of {len}");
                    assert_eq!(heights[i].to_bits(), sea.water_height(xs[i], ys[i]).to_bits(), "{name} point {i}");
                    // Backtracked (a trial rejected) or gave up: the paths beside the plain step.
                    hard += usize::from(len == n && want.evaluations > want.iterations + 1);
                    failed += usize::from(len == n && want.status != QueryStatus::Converged);
                }
            }
            // The fixed point stays beside Newton, one query at a time.
            let mut out = vec![blank; 9];
            sea.height_queries(&xs[..9], &ys[..9], HeightMethod::fixed_point(4), &mut out);
            for i in 0..9 {
                assert_eq!(key(&out[i]), key(&sea.height_at(xs[i], ys[i], HeightMethod::fixed_point(4))));
            }
        }
        if chop.is_some() {
            // Choppiness 4 folds the storm's crests: measured 14 of 602 queries unconverged.
            assert!(hard > 0 && failed > 0, "the choppy storm: {hard} backtracked, {failed} unconverged");
        }
    }
}
