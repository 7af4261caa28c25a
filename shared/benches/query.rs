//! Height queries on the open ocean: the talk's fixed point (1, 2, 4, 8 iterations) and the
//! safeguarded Newton method, bilinear and bicubic; and a plain displacement sample.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use swell_shared::{scene, Filter, HeightMethod, SeaState, WorldTime};

fn bench(c: &mut Criterion) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/open_ocean.toml");
    let world = scene::load(path).expect("scene").world;
    let sea = SeaState::at(world, WorldTime::from_micros(10_000_000_000)).expect("valid");
    let points: Vec<[f64; 2]> = (0..256).map(|i| [i as f64 * 7.31 - 900.0, i as f64 * -3.97 + 400.0]).collect();
    for filter in [Filter::Bilinear, Filter::Bicubic] {
        c.bench_function(&format!("displacement/{filter:?}"), |b| {
            b.iter(|| {
                for p in &points {
                    black_box(sea.displacement(p[0], p[1], filter));
                }
            })
        });
    }
    let mut sea = sea;
    for filter in [Filter::Bilinear, Filter::Bicubic] {
        sea.set_filter(filter);
        for (name, method) in [
            ("fixed_point_1", HeightMethod::fixed_point(1)),
            ("fixed_point_2", HeightMethod::fixed_point(2)),
            ("fixed_point_4", HeightMethod::fixed_point(4)),
            ("fixed_point_8", HeightMethod::fixed_point(8)),
            ("newton", HeightMethod::robust()),
        ] {
            c.bench_function(&format!("height_at_x256/{filter:?}/{name}"), |b| {
                b.iter(|| {
                    for p in &points {
                        black_box(sea.height_at(p[0], p[1], method));
                    }
                })
            });
        }
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
