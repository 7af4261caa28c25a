//! eWave CPU reference: milliseconds per step (one forward and two inverse complex FFTs,
//! the exact operator, a moving hull source) for 128^2 and 256^2 grids.

use criterion::{criterion_group, criterion_main, Criterion};
use swell_shared::ewave::{EwaveConfig, EwaveSolver, HullSource};

fn bench(c: &mut Criterion) {
    for n in [128usize, 256] {
        let mut s = EwaveSolver::new(EwaveConfig::new(n, 0.5), [0, 0]).expect("valid");
        let centre = n as f64 * 0.25;
        s.add_hull(HullSource::new([centre, centre], [4.0, 1.0], 12.0, 4.0, 0.3)).expect("valid hull");
        c.bench_function(&format!("ewave_step/{n}x{n}"), |b| b.iter(|| s.step(1.0 / 30.0).expect("step")));
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
