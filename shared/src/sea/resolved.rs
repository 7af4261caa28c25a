//! The resolved sea: what a scene's parameters become once the spectra are evaluated and
//! the bands laid out (each spectrum's derived parameters, each band's patch, ring and
//! variances). `swell-server plan` prints it, with the role planner's decisions
//! ([`crate::planner`]) beside it when a whole scene is resolved.
//!
//! Not to be mistaken for the planner: this module describes *the sea* (the same for every
//! process); the planner decides *the work* each role runs on it.

use serde::Serialize;
use serde_json::{json, Value};

use crate::planner::{plan_scene, Agreement, ClientView, Feature, PlanError, RolePlan};
use crate::scene::Scene;
use crate::sea::dispersion;
use crate::sea::spectrum::{integrate_log, peak_frequency, Jonswap};
use crate::sea::spreading::Spreading;
use crate::sea::time::WorldTime;
use crate::sea::SeaState;
use crate::world::WorldParams;

/// One band of the resolved sea.
#[derive(Debug, Clone, Serialize)]
pub struct ResolvedBand {
    /// Band index (0 = largest patch).
    pub index: usize,
    /// Patch side, m.
    pub patch_m: f64,
    /// FFT size.
    pub n: usize,
    /// Grid spacing, m.
    pub dx_m: f64,
    /// Inner ring radius, rad/m.
    pub k_min: f64,
    /// Outer ring radius, rad/m.
    pub k_max: f64,
    /// Active `{k, -k}` mode pairs.
    pub active_pairs: usize,
    /// Expected height variance: the sum of its modes' energies, each the spectrum integrated
    /// over the mode's lattice cell and the band's ring ([`crate::sea::cells`]), m^2.
    pub variance_expected_m2: f64,
    /// Spatial variance of the generated height field at `t = 0`, m^2.
    pub variance_realized_m2: f64,
}

/// One spectrum component of the resolved sea.
#[derive(Debug, Clone, Serialize)]
pub struct ResolvedSpectrum {
    /// Label from the scene.
    pub label: String,
    /// Wind speed at 10 m, m/s.
    pub wind_speed_mps: f64,
    /// Direction the wind blows towards, rad from +x.
    pub wind_dir_rad: f64,
    /// Fetch as given, m.
    pub fetch_m: f64,
    /// Fetch used (capped at full development), m.
    pub fetch_effective_m: f64,
    /// Peak enhancement.
    pub gamma: f64,
    /// Amplitude override.
    pub amplitude: f64,
    /// Low-pass wavenumber, rad/m (null: none).
    pub lowpass_k: Option<f64>,
    /// Phillips constant.
    pub alpha: f64,
    /// Peak angular frequency, rad/s (null for a flat component).
    pub omega_peak_rad_s: Option<f64>,
    /// `{"name": ..., "parameters": {...}}`.
    pub spreading: Value,
    /// Significant height of this component's whole spectrum (depth factor, amplitude and
    /// low-pass included), m.
    pub hs_spectrum_m: f64,
}

/// The resolved sea of a world (and, for a scene, the role plans beside it).
#[derive(Debug, Clone, Serialize)]
pub struct ResolvedSea {
    /// Scene name.
    pub scene: String,
    /// World seed.
    pub seed: u64,
    /// Depth, m (null: deep water).
    pub depth_m: Option<f64>,
    /// Choppiness lambda.
    pub choppiness: f64,
    /// The spectra.
    pub spectra: Vec<ResolvedSpectrum>,
    /// The bands.
    pub bands: Vec<ResolvedBand>,
    /// `4 sqrt(sum of expected band variances)`, m.
    pub hs_expected_m: f64,
    /// `4 sqrt(sum of realized band variances)`, m.
    pub hs_realized_m: f64,
    /// Peak period of the summed spectrum, s (null for a flat sea).
    pub peak_period_s: Option<f64>,
    /// Peak wavelength at the scene's depth, m (null for a flat sea).
    pub peak_wavelength_m: Option<f64>,
    /// Where the omnidirectional spectrum's peak falls among the bands (null for a flat
    /// sea): [`crate::sea::placement`].
    pub peak: Option<ResolvedPeak>,
    /// The planner's decisions for the server and for a client (a scene's plan only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub features: Option<RoleFeatures>,
    /// The server's bands, sizes and decisions (a scene's plan only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub server: Option<RolePlan>,
    /// A client's bands, sizes and decisions, for the planner's default view (a scene's
    /// plan only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub client: Option<RolePlan>,
    /// How the two roles agree and the errors the plan states (a scene's plan only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub agreement: Option<Agreement>,
}

/// The spectral peak among the bands.
#[derive(Debug, Clone, Serialize)]
pub struct ResolvedPeak {
    /// The omnidirectional spectrum's peak wavenumber, rad/m.
    pub k: f64,
    /// Its half-power points, rad/m.
    pub k_lo: f64,
    /// See `k_lo`.
    pub k_hi: f64,
    /// The band whose ring holds `k`.
    pub band: usize,
    /// Whether that ring holds both half-power points.
    pub inside: bool,
    /// That band's lattice cells across the half-width `(k_hi - k_lo) / 2`.
    pub cells_across_half_width: f64,
    /// The scene's `bands.peak_cells` (null: the patches as written).
    pub peak_cells: Option<f64>,
    /// The scene's `bands.largest_patch_m`, m.
    pub largest_patch_written_m: f64,
    /// The largest patch the sea uses (placed when `peak_cells` is set), m.
    pub largest_patch_m: f64,
}

/// The planner's feature lists of both roles.
#[derive(Debug, Clone, Serialize)]
pub struct RoleFeatures {
    /// The server's.
    pub server: Vec<Feature>,
    /// A client's.
    pub client: Vec<Feature>,
}

fn spreading_value(s: &Spreading) -> Value {
    let parameters = match *s {
        Spreading::Cos2s { s, swell } => json!({ "s": s, "swell": swell }),
        Spreading::Hasselmann { swell } => json!({ "swell": swell }),
        Spreading::DonelanBanner => json!({}),
    };
    json!({ "name": s.name(), "parameters": parameters })
}

/// Bracket of angular frequencies (rad/s) that holds any sea Swell represents.
const OMEGA_RANGE: (f64, f64) = (1e-3, 200.0);

fn resolve_spectrum(j: &Jonswap, depth: f64) -> ResolvedSpectrum {
    let m0 =
        integrate_log(|w| j.s_omega_at_k(dispersion::wavenumber(w, depth), depth), OMEGA_RANGE.0, OMEGA_RANGE.1, 6000);
    ResolvedSpectrum {
        label: j.label.clone(),
        wind_speed_mps: j.wind_speed_mps,
        wind_dir_rad: j.wind_dir_rad,
        fetch_m: j.fetch_m,
        fetch_effective_m: j.effective_fetch(),
        gamma: j.gamma,
        amplitude: j.amplitude,
        lowpass_k: j.lowpass_k,
        alpha: j.alpha(),
        omega_peak_rad_s: Some(j.omega_peak()).filter(|w| w.is_finite()),
        spreading: spreading_value(&j.spreading),
        hs_spectrum_m: 4.0 * m0.max(0.0).sqrt(),
    }
}

/// Resolves the sea of `world` (builds and evaluates the sea once, at `t = 0`).
pub fn resolve_world(name: &str, world: &WorldParams) -> Result<ResolvedSea, crate::sea::bands::BandError> {
    let mut sea = SeaState::new(world.clone())?;
    sea.update(WorldTime::ZERO);
    let bands: Vec<ResolvedBand> = sea
        .cascades()
        .iter()
        .zip(sea.bands())
        .map(|(c, f)| {
            let s = c.spec();
            ResolvedBand {
                index: s.index,
                patch_m: s.patch_m,
                n: s.n,
                dx_m: s.dx(),
                k_min: s.k_min,
                k_max: s.k_max,
                active_pairs: c.active_pairs(),
                variance_expected_m2: c.variance_expected(),
                variance_realized_m2: f.height_variance(),
            }
        })
        .collect();
    let specs: Vec<_> = sea.cascades().iter().map(|c| *c.spec()).collect();
    let resolved_peak = crate::sea::placement::peak(world).and_then(|p| {
        let b = crate::sea::placement::band_of(&specs, &p)?;
        Some(ResolvedPeak {
            k: p.k,
            k_lo: p.k_lo,
            k_hi: p.k_hi,
            band: b,
            inside: p.inside(&specs[b]),
            cells_across_half_width: p.cells(&specs[b]),
            peak_cells: world.bands.peak_cells,
            largest_patch_written_m: world.bands.largest_patch_m,
            largest_patch_m: specs[0].patch_m,
        })
    });
    let depth = world.depth();
    let omni = |w: f64| world.s_omega_at_k(dispersion::wavenumber(w, depth));
    let peak = peak_frequency(omni, OMEGA_RANGE.0, OMEGA_RANGE.1);
    Ok(ResolvedSea {
        scene: name.to_string(),
        seed: world.seed,
        depth_m: world.depth_m,
        choppiness: world.choppiness,
        spectra: world.spectra.iter().map(|j| resolve_spectrum(j, depth)).collect(),
        hs_expected_m: 4.0 * bands.iter().map(|b| b.variance_expected_m2).sum::<f64>().sqrt(),
        hs_realized_m: 4.0 * bands.iter().map(|b| b.variance_realized_m2).sum::<f64>().sqrt(),
        bands,
        peak_period_s: peak.map(|w| std::f64::consts::TAU / w),
        peak_wavelength_m: peak.map(|w| std::f64::consts::TAU / dispersion::wavenumber(w, depth)),
        peak: resolved_peak,
        features: None,
        server: None,
        client: None,
        agreement: None,
    })
}

/// The resolved sea of a scene, and the planner's decisions for the server and
/// for a client with the default view ([`ClientView::default`]).
pub fn resolve_scene(scene: &Scene) -> Result<ResolvedSea, PlanError> {
    let mut plan = resolve_world(&scene.name, &scene.world)?;
    let p = plan_scene(scene, &ClientView::default())?;
    plan.features = Some(RoleFeatures { server: p.server.features.clone(), client: p.client.features.clone() });
    plan.server = Some(p.server);
    plan.client = Some(p.client);
    plan.agreement = Some(p.agreement);
    Ok(plan)
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".to_string(), |x| format!("{x:.digits$}"))
}

impl ResolvedSea {
    /// The resolved sea (and plans) as a readable table.
    pub fn to_table(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let depth = self.depth_m.map_or("deep".to_string(), |d| format!("{d} m"));
        let _ =
            writeln!(s, "scene {:?}  seed {}  depth {}  choppiness {}", self.scene, self.seed, depth, self.choppiness);
        let _ = writeln!(
            s,
            "Hs expected {:.3} m  realized {:.3} m  peak period {} s  peak wavelength {} m",
            self.hs_expected_m,
            self.hs_realized_m,
            opt(self.peak_period_s, 2),
            opt(self.peak_wavelength_m, 1)
        );
        if let Some(p) = &self.peak {
            let placed = match p.peak_cells {
                Some(c) => format!(
                    "; placed for {c} cells: largest patch {:.3} m (written {:.3} m)",
                    p.largest_patch_m, p.largest_patch_written_m
                ),
                None => String::new(),
            };
            let _ = writeln!(
                s,
                "peak k {:.4} rad/m (half power {:.4} to {:.4}) in band {}, {}, {:.2} cells across its half-width{placed}",
                p.k,
                p.k_lo,
                p.k_hi,
                p.band,
                if p.inside { "inside its ring" } else { "across a ring boundary" },
                p.cells_across_half_width
            );
        }
        let _ = writeln!(s, "\nspectra");
        let _ = writeln!(
            s,
            "  {:<16} {:>7} {:>7} {:>11} {:>11} {:>5} {:>5} {:>8} {:>8} {:>7}  spreading",
            "label", "U m/s", "dir", "fetch m", "used m", "gamma", "amp", "lowpass", "wp", "Hs m"
        );
        for p in &self.spectra {
            let _ = writeln!(
                s,
                "  {:<16} {:>7.2} {:>7.3} {:>11.0} {:>11.0} {:>5.2} {:>5.2} {:>8} {:>8} {:>7.3}  {}",
                p.label,
                p.wind_speed_mps,
                p.wind_dir_rad,
                p.fetch_m,
                p.fetch_effective_m,
                p.gamma,
                p.amplitude,
                opt(p.lowpass_k, 3),
                opt(p.omega_peak_rad_s, 3),
                p.hs_spectrum_m,
                p.spreading
            );
        }
        let _ = writeln!(s, "\nbands");
        let _ = writeln!(
            s,
            "  {:>4} {:>10} {:>5} {:>8} {:>9} {:>9} {:>6} {:>12} {:>12}",
            "band", "patch m", "n", "dx m", "k_min", "k_max", "pairs", "var exp m2", "var real m2"
        );
        for b in &self.bands {
            let _ = writeln!(
                s,
                "  {:>4} {:>10.3} {:>5} {:>8.4} {:>9.4} {:>9.4} {:>6} {:>12.6} {:>12.6}",
                b.index,
                b.patch_m,
                b.n,
                b.dx_m,
                b.k_min,
                b.k_max,
                b.active_pairs,
                b.variance_expected_m2,
                b.variance_realized_m2
            );
        }
        if let (Some(server), Some(client), Some(agreement)) = (&self.server, &self.client, &self.agreement) {
            for r in [server, client] {
                let bands: Vec<String> = r.bands.iter().map(|b| format!("{}@{}", b.index, b.n)).collect();
                let _ = writeln!(s, "\n{:?} plan: bands {}", r.role, bands.join(" "));
                for f in &r.features {
                    let on = if f.enabled { "on" } else { "off" };
                    let saved = 100.0 * f.cost_saved.relative;
                    let _ = writeln!(s, "  {:<8} {on:<3} saves {saved:>5.1}%  {}", f.name, f.reason);
                }
            }
            let _ = writeln!(s, "\nagreement: {}", agreement.statement);
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plan_of_the_default_scene_is_consistent() {
        let path = format!("{}/../scenes/open_ocean.toml", env!("CARGO_MANIFEST_DIR"));
        let scene = crate::scene::load(path).unwrap();
        let plan = resolve_scene(&scene).unwrap();
        assert_eq!(plan.bands.len(), 4);
        // The bands hold almost all of the spectrum's energy: Hs from the bands against
        // the continuous spectra's combined Hs.
        let hs_spec = 4.0 * plan.spectra.iter().map(|p| (p.hs_spectrum_m / 4.0).powi(2)).sum::<f64>().sqrt();
        assert!((plan.hs_expected_m / hs_spec - 1.0).abs() < 0.02, "{} vs {}", plan.hs_expected_m, hs_spec);
        // One realization is within sampling error of the expectation.
        assert!((plan.hs_realized_m / plan.hs_expected_m - 1.0).abs() < 0.1);
        let tp = plan.peak_period_s.unwrap();
        assert!(tp > 5.0 && tp < 15.0, "peak period {tp}");
        let v = serde_json::to_value(&plan).unwrap();
        assert!(v["depth_m"].is_null());
        assert_eq!(v["spectra"][1]["spreading"]["name"], "cos2s");
        assert!(plan.to_table().contains("var exp m2"));
    }

    /// The peak's wavelength is its period's on deep water (`g T^2 / 2 pi`), and the table
    /// shows the figures it holds: the peak, each band's line and each feature's saving in
    /// percent; a figure that is missing shows as a dash.
    #[test]
    fn the_table_shows_the_resolved_figures() {
        let path = format!("{}/../scenes/open_ocean.toml", env!("CARGO_MANIFEST_DIR"));
        let scene = crate::scene::load(path).unwrap();
        let plan = resolve_scene(&scene).unwrap();
        let (tp, wl) = (plan.peak_period_s.unwrap(), plan.peak_wavelength_m.unwrap());
        let deep = dispersion::GRAVITY * tp * tp / std::f64::consts::TAU;
        assert!(plan.depth_m.is_none() && (wl / deep - 1.0).abs() < 1e-9, "{wl} m against {deep} m");
        let table = plan.to_table();
        assert!(table.contains(&format!("peak period {tp:.2} s  peak wavelength {wl:.1} m")), "{table}");
        let b = &plan.bands[2];
        let line = format!("{:>4} {:>10.3} {:>5} {:>8.4}", b.index, b.patch_m, b.n, b.dx_m);
        assert!(table.contains(&line), "{line:?} in {table}");
        let server = plan.server.as_ref().unwrap();
        let f = server.features.iter().find(|f| f.cost_saved.relative > 0.0).expect("a feature that saves");
        let saved = format!("saves {:>5.1}%  {}", 100.0 * f.cost_saved.relative, f.reason);
        assert!(table.contains(&saved), "{saved:?} in {table}");
        assert_eq!(opt(None, 2), "-");
        assert_eq!(opt(Some(1.23456), 2), "1.23");
        let calm = ResolvedSea { peak_period_s: None, peak_wavelength_m: None, ..plan };
        assert!(calm.to_table().contains("peak period - s  peak wavelength - m"));
    }
}
