//! The scene planner against the real cascades: the plans of the shipped scenes, the size
//! model against measured differences, planned against full seas at the ships, and the foam
//! model against the CPU foam.

use std::collections::BTreeSet;

use swell_shared::planner::{self, plan_scene, BandStatus, ClientView, Plan};
use swell_shared::scene::{self, Scene};
use swell_shared::sea::foam::{FoamField, FoamParams};
use swell_shared::sea::BandChoice;
use swell_shared::{Filter, HeightMethod, SeaState, WorldTime};

const SCENES: [&str; 4] = ["calm_lake", "open_ocean", "storm", "harbor_battle"];

fn load(name: &str) -> Scene {
    scene::load(format!("{}/../scenes/{name}.toml", env!("CARGO_MANIFEST_DIR"))).unwrap_or_else(|e| panic!("{e}"))
}

fn plan(name: &str) -> Plan {
    plan_scene(&load(name), &ClientView::default()).unwrap()
}

/// The golden tests' image: 192 x 108 pixels of the default view.
fn small_view() -> ClientView {
    ClientView { height_px: 108, ..Default::default() }
}

/// A deterministic stream of uniform numbers in [0, 1) (SplitMix64).
struct Draws(u64);
impl Draws {
    fn next(&mut self) -> f64 {
        self.0 = swell_shared::hash::mix64(self.0);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}

#[test]
fn four_scenes_give_four_different_plans() {
    let mut signatures = BTreeSet::new();
    for name in SCENES {
        let p = plan(name);
        for r in [&p.server, &p.client] {
            let mut names: Vec<&str> = r.features.iter().map(|f| f.name.as_str()).collect();
            names.sort_unstable();
            assert_eq!(
                names,
                ["band0", "band1", "band2", "band3", "buoyancy", "ewave", "fields", "foam", "spray", "swell"]
            );
            for f in &r.features {
                // Decisions that depend on the scene state the numbers that made them.
                let numeric = f.name.starts_with("band") || (r.role == planner::Role::Client && f.name == "foam");
                assert!(
                    !numeric || f.reason.chars().any(|c| c.is_ascii_digit()),
                    "{name} {}: no number in {:?}",
                    f.name,
                    f.reason
                );
                assert!(!f.reason.is_empty());
                assert!((0.0..=1.0).contains(&f.cost_saved.relative), "{name} {}: {:?}", f.name, f.cost_saved);
                if f.name.starts_with("band") {
                    let b: usize = f.name[4..].parse().unwrap();
                    assert_eq!(f.enabled, r.bands.iter().any(|c| c.index == b), "{name} {}", f.name);
                }
            }
        }
        let on = |r: &planner::RolePlan| {
            r.features
                .iter()
                .filter(|f| f.enabled && !f.name.starts_with("band"))
                .map(|f| f.name.clone())
                .collect::<Vec<_>>()
        };
        let sig = format!(
            "server {:?} {:?} | client {:?} {:?} {:?}",
            p.server.bands,
            on(&p.server),
            p.client.bands,
            p.client.roughness_bands().iter().map(|b| b.0).collect::<Vec<_>>(),
            on(&p.client)
        );
        println!("{name}: {sig}");
        assert!(signatures.insert(sig.clone()), "{name} plans like another scene: {sig}");
    }
}

#[test]
fn calm_lake_plans_at_most_two_bands_without_foam_spray_or_ewave() {
    let scene = load("calm_lake");
    for view in [ClientView::default(), small_view()] {
        let p = plan_scene(&scene, &view).unwrap();
        for r in [&p.server, &p.client] {
            for f in ["foam", "spray", "ewave", "buoyancy", "swell"] {
                assert!(!r.feature(f).unwrap().enabled, "{:?} {f}: {}", r.role, r.feature(f).unwrap().reason);
            }
            assert!(!(r.foam || r.spray || r.ewave || r.buoyancy));
        }
        assert!(p.server.bands.len() <= 2, "server bands {:?}", p.server.bands);
        // Band 0 (wavelengths over 10 m under a 3 m/s breeze over 2 km) holds nothing.
        assert_eq!(p.client.band_decisions[0].status, BandStatus::Dropped);
        println!("calm lake at {} px: client bands {:?}", view.height_px, p.client.bands);
    }
    // At the golden images' size the ripple band is below the pixels everywhere: two bands.
    let p = plan_scene(&scene, &small_view()).unwrap();
    assert!(p.client.bands.len() <= 2, "client bands {:?}", p.client.bands);
    assert_eq!(p.client.band_decisions[3].status, BandStatus::Roughness);
    // The storm, on the other hand, foams, and every scene with ships runs eWave on clients.
    let storm = plan("storm");
    assert!(storm.client.foam && storm.client.spray && storm.client.ewave && !storm.server.foam);
    assert!(storm.server.buoyancy && !storm.client.buoyancy);
    assert!(plan("harbor_battle").client.feature("ewave").unwrap().reason.contains("explosions"));
}

#[test]
fn size_model_predicts_the_measured_difference() {
    // The bilinear height at random points of one band computed at a smaller size against
    // the scene's size, against the planner's closed form.
    let mut d = Draws(0x9_1a2b);
    for (name, band, n) in [("open_ocean", 2, 64), ("storm", 3, 64), ("harbor_battle", 3, 16), ("open_ocean", 0, 64)] {
        let world = load(name).world;
        let full_n = world.bands.size(band);
        let predicted = planner::predicted_size_difference_m(&world, band, n, full_n).unwrap();
        let mut diffs = Vec::new();
        for t_s in [0.0, 37.0, 1e4] {
            let t = WorldTime::from_secs_f64(t_s).unwrap();
            let small = SeaState::at_bands(&world, &[BandChoice { index: band, n }], t);
            let big = SeaState::at_bands(&world, &[BandChoice { index: band, n: full_n }], t);
            for _ in 0..1500 {
                let (x, y) = (2000.0 * d.next() - 1000.0, 2000.0 * d.next() - 1000.0);
                let (a, b) =
                    (small.displacement(x, y, Filter::Bilinear)[2], big.displacement(x, y, Filter::Bilinear)[2]);
                diffs.push(a - b);
            }
        }
        let measured = rms(&diffs);
        println!("{name} band {band} N {n} vs {full_n}: measured {measured:.4e} m, predicted {predicted:.4e} m");
        assert!(
            (measured / predicted - 1.0).abs() < 0.2,
            "{name} band {band}: measured {measured}, predicted {predicted}"
        );
    }
}

trait AtBands {
    fn at_bands(world: &swell_shared::WorldParams, bands: &[BandChoice], t: WorldTime) -> SeaState;
}
impl AtBands for SeaState {
    fn at_bands(world: &swell_shared::WorldParams, bands: &[BandChoice], t: WorldTime) -> SeaState {
        let mut s = SeaState::with_bands(world.clone(), bands).unwrap();
        s.update(t);
        s
    }
}

#[test]
fn planned_and_full_seas_agree_at_the_ships_within_the_stated_error() {
    let mut d = Draws(0x5417);
    for name in SCENES {
        let scene = load(name);
        let p = plan_scene(&scene, &ClientView::default()).unwrap();
        let a = &p.agreement;
        let at_scene_size: Vec<BandChoice> =
            p.server.bands.iter().map(|b| BandChoice { index: b.index, n: scene.world.bands.size(b.index) }).collect();
        // The ships where they start (sailing does not depend on the sea), and random points.
        let mut points: Vec<(f64, f64)> = scene.ships.iter().map(|s| (s.x_m, s.y_m)).collect();
        while points.len() < 12 {
            points.push((400.0 * d.next() - 200.0, 400.0 * d.next() - 200.0));
        }
        let (mut kept, mut all) = (Vec::new(), Vec::new());
        for k in 0..40 {
            let t = WorldTime::from_secs_f64(0.5 * k as f64).unwrap();
            let planned = SeaState::at_bands(&scene.world, &p.server.bands, t);
            let same_bands = SeaState::at_bands(&scene.world, &at_scene_size, t);
            let full = SeaState::at(scene.world.clone(), t).unwrap();
            for &(x, y) in &points {
                let h = planned.height_at(x, y, HeightMethod::robust()).height_m;
                kept.push(h - same_bands.height_at(x, y, HeightMethod::robust()).height_m);
                all.push(h - full.height_at(x, y, HeightMethod::robust()).height_m);
            }
        }
        let worst = kept.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let whole = (a.server_height_rms_m.powi(2) + a.dropped_height_rms_m.powi(2)).sqrt();
        println!(
            "{name}: on the kept bands RMS {:.3e} m (stated {:.3e}), worst {worst:.3e} m (bound {:.3e}); against the \
             full sea RMS {:.3e} m (stated {whole:.3e})",
            rms(&kept),
            a.server_height_rms_m,
            a.server_height_bound_m,
            rms(&all),
        );
        assert!(
            worst <= a.server_height_bound_m + 1e-6,
            "{name}: worst {worst} over the bound {}",
            a.server_height_bound_m
        );
        assert!(
            rms(&kept) <= 1.25 * a.server_height_rms_m + 1e-6,
            "{name}: RMS {} vs {}",
            rms(&kept),
            a.server_height_rms_m
        );
        assert!(rms(&all) <= 1.25 * whole + 1e-6, "{name}: against the full sea {} vs {whole}", rms(&all));
    }
}

#[test]
fn planned_sea_counts_only_its_bands() {
    let scene = load("calm_lake");
    let p = plan_scene(&scene, &ClientView::default()).unwrap();
    let mut sea = p.server.sea(scene.world.clone()).unwrap();
    for k in 1..=5 {
        sea.update(WorldTime::from_micros(k * 100_000));
    }
    let c = sea.counters();
    assert_eq!(c.band_updates, 5 * p.server.bands.len() as u64);
    // The server's sea: two packed transforms a band (the displacement fields).
    assert_eq!(c.transforms, 2 * c.band_updates);
    assert_eq!(c.transforms, 5 * p.server.transforms_per_step);
    assert_eq!(sea.band_choices(), p.server.bands);
    // Bad subsets name the field.
    for (bad, field) in [
        (vec![BandChoice { index: 4, n: 64 }], "index"),
        (vec![BandChoice { index: 1, n: 64 }, BandChoice { index: 1, n: 64 }], "index"),
        (vec![BandChoice { index: 1, n: 100 }], "n"),
        (vec![BandChoice { index: 1, n: 8 }], "n"),
    ] {
        assert_eq!(SeaState::with_bands(scene.world.clone(), &bad).unwrap_err().field, field, "{bad:?}");
    }
    // A bad view is an error, not a panic.
    let v = ClientView { fov_y_rad: f64::NAN, ..Default::default() };
    assert!(plan_scene(&scene, &v).is_err());
}

#[test]
fn foam_model_matches_the_cpu_foam() {
    // Grow foam on the CPU over 6 s (2.4 fade times) and compare the mean energy with the
    // planner's steady state, (1 - exp(-6 / decay)) of the way there.
    let params = FoamParams::default();
    for name in ["calm_lake", "storm", "harbor_battle"] {
        let world = load(name).world;
        let mut sea = SeaState::new(world.clone()).unwrap();
        let mut foam: Vec<FoamField> = sea.bands().iter().map(|b| FoamField::new(b.spec.n)).collect();
        let (dt, steps) = (0.1, 60);
        for k in 1..=steps {
            sea.update(WorldTime::from_secs_f64(1000.0 + dt * k as f64).unwrap());
            for (f, b) in foam.iter_mut().zip(sea.bands()) {
                f.step(b, dt, &params);
            }
        }
        let growth = 1.0 - (-(dt * steps as f64) / f64::from(params.decay_s)).exp();
        let mut measured = 0.0;
        let mut predicted = 0.0;
        for (b, f) in foam.iter().enumerate() {
            let m = f.energy().iter().map(|&e| f64::from(e)).sum::<f64>() / f.energy().len() as f64;
            let (prob, e) = planner::foam_statistics(&world, b, &params).unwrap();
            println!(
                "{name} band {b}: P(J < thr) {prob:.3e}, steady energy {e:.3e}, grown {:.3e}, measured {m:.3e}",
                e * growth
            );
            measured += m;
            predicted += e * growth;
        }
        let p = plan_scene(&load(name), &ClientView::default()).unwrap();
        println!("{name}: measured {measured:.3e}, predicted {predicted:.3e}, foam {}", p.client.foam);
        assert_eq!(measured >= planner::FOAM_ENERGY_FLOOR, p.client.foam, "{name}: measured {measured}");
        if predicted > 1e-4 {
            let ratio = measured / predicted;
            assert!((0.6..1.6).contains(&ratio), "{name}: measured {measured} against predicted {predicted}");
        } else {
            assert!(measured < 1e-4, "{name}: measured {measured} where the model predicts {predicted}");
        }
    }
}

/// The server's field set leaves the heights exactly as every field gives them: on each
/// scene, the server plan's sea (displacement fields, two transforms a band) and a sea of the
/// same bands with all eight fields (four) hold bit-identical displacement fields, and every
/// height query (the robust Newton, the talk's fixed point, bilinear and bicubic) answers bit
/// for bit the same, at two times and 200 points.
#[test]
fn server_fields_give_the_all_field_heights_bit_for_bit() {
    use swell_shared::cascade::FieldSet;
    for name in SCENES {
        let scene = load(name);
        let server = plan_scene(&scene, &ClientView::default()).unwrap().server;
        assert_eq!(server.fields, FieldSet::Displacement, "{name}");
        let mut lean = server.sea(scene.world.clone()).unwrap();
        let mut all = SeaState::with_fields(scene.world.clone(), &server.bands, FieldSet::All).unwrap();
        for t in [WorldTime::from_micros(3_250_000), WorldTime::from_micros(86_400_000_123)] {
            lean.update(t);
            all.update(t);
            for (a, b) in lean.bands().iter().zip(all.bands()) {
                for j in 0..2 {
                    let bits = |f: &swell_shared::cascade::BandFields| -> Vec<(u32, u32)> {
                        f.packed(j).iter().map(|c| (c.re.to_bits(), c.im.to_bits())).collect()
                    };
                    assert!(bits(a) == bits(b), "{name}: band {} transform {j} differs", a.spec.index);
                }
            }
            let mut d = Draws(0x5e55 + t.as_micros() as u64);
            for _ in 0..200 {
                let (x, y) = (d.next() * 2000.0 - 1000.0, d.next() * 2000.0 - 1000.0);
                for filter in [Filter::Bilinear, Filter::Bicubic] {
                    lean.set_filter(filter);
                    all.set_filter(filter);
                    for m in [HeightMethod::robust(), HeightMethod::fixed_point(4)] {
                        let (p, q) = (lean.height_at(x, y, m), all.height_at(x, y, m));
                        let key = |h: swell_shared::height::HeightQuery| {
                            (h.height_m.to_bits(), h.residual_m.to_bits(), h.iterations, h.status)
                        };
                        assert_eq!(key(p), key(q), "{name} {filter:?} {m:?} at ({x}, {y})");
                    }
                }
            }
        }
        assert_eq!(2 * lean.counters().transforms, all.counters().transforms, "{name}");
    }
}
