//! The work-precision report: runs every study and the extreme-case suite, then writes
//! `report.md`, `report.json` and one PNG per plot.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use serde_json::Value;

use crate::extremes::{CaseResult, Outcome};
use crate::study::{Size, Study};
use crate::{
    buoyancy_study, clock_study, ewave_study, gpu_study, plot, query_study, sea_study, spring_study, time_study,
};

/// What to run and where to write it.
#[derive(Debug, Clone)]
pub struct Options {
    /// Sizes of the studies.
    pub size: Size,
    /// Output folder.
    pub out: PathBuf,
    /// Folder of the shipped scenes.
    pub scenes: PathBuf,
    /// The `swell-client` binary for study 8 (None: not available).
    pub client: Option<PathBuf>,
    /// The command line, recorded in the report.
    pub command: String,
}

/// Everything the report holds (this is `report.json`).
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// The command that produced it.
    pub command: String,
    /// Run size.
    pub size: Size,
    /// Hardware threads of the machine (every study runs on one).
    pub hardware_threads: usize,
    /// The studies, in order.
    pub studies: Vec<Study>,
    /// The stiff and extreme case suite.
    pub extremes: Vec<CaseResult>,
    /// Wall time of the whole run, s.
    pub wall_s: f64,
}

/// A progress bar on stderr, hidden when stderr is not a terminal.
fn progress(len: u64) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(len);
    if let Ok(style) = ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} {msg}") {
        bar.set_style(style.progress_chars("=> "));
    }
    bar
}

/// Runs every study and the suite.
pub fn run(opts: &Options) -> anyhow::Result<Report> {
    let start = Instant::now();
    let load = |name: &str| {
        let path = opts.scenes.join(format!("{name}.toml"));
        swell_shared::scene::load(&path).with_context(|| format!("loading {}", path.display()))
    };
    let open_ocean = load("open_ocean")?;
    let storm = load("storm")?;
    type StudyFn<'a> = Box<dyn FnOnce() -> anyhow::Result<Study> + 'a>;
    let size = opts.size;
    let ocean_scene = opts.scenes.join("open_ocean.toml");
    let client = opts.client.clone();
    let studies: Vec<(&str, StudyFn)> = vec![
        ("1 sea", Box::new(|| sea_study::run(&open_ocean.world, size))),
        ("2 height queries", Box::new(|| query_study::run(&storm.world, size))),
        ("3 buoyancy", Box::new(|| buoyancy_study::study(&storm, size))),
        ("4 eWave", Box::new(|| ewave_study::run(size))),
        ("5 spring", Box::new(|| spring_study::run(size))),
        ("6 time", Box::new(|| time_study::run(&open_ocean.world, size))),
        ("7 clock sync", Box::new(|| clock_study::run(size))),
        ("8 GPU", Box::new(move || gpu_study::run(&ocean_scene, client.as_deref(), size))),
    ];
    let bar = progress(studies.len() as u64 + 1);
    let mut done = Vec::new();
    for (name, f) in studies {
        bar.set_message(format!("study {name}"));
        let t0 = Instant::now();
        let mut study = f().with_context(|| format!("study {name}"))?;
        study.wall_s = t0.elapsed().as_secs_f64();
        done.push(study);
        bar.inc(1);
    }
    bar.set_message("extreme cases");
    let extremes = crate::extremes::run(&opts.scenes);
    bar.inc(1);
    bar.finish_and_clear();
    Ok(Report {
        command: opts.command.clone(),
        size,
        hardware_threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
        studies: done,
        extremes,
        wall_s: start.elapsed().as_secs_f64(),
    })
}

/// A table cell: numbers to 3 significant figures, integers as they are.
pub fn cell(v: &Value) -> String {
    match v {
        Value::Null => "n/a".into(),
        Value::Bool(b) => if *b { "yes" } else { "no" }.into(),
        Value::String(s) => s.replace('|', "\\|"),
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                return i.to_string();
            }
            let x = n.as_f64().unwrap_or(f64::NAN);
            let a = x.abs();
            if x == 0.0 {
                "0".into()
            } else if x.fract() == 0.0 && a < 1e7 {
                format!("{x:.0}")
            } else if (1e-3..1e5).contains(&a) {
                let digits = (2 - a.log10().floor() as i32).max(0) as usize;
                format!("{x:.digits$}")
            } else {
                format!("{x:.2e}")
            }
        }
        other => other.to_string(),
    }
}

/// The PNG file names of a study's plots.
pub fn plot_files(study: &Study) -> Vec<String> {
    (0..study.plots.len())
        .map(|i| if i == 0 { format!("{}.png", study.id) } else { format!("{}_{}.png", study.id, i + 1) })
        .collect()
}

/// The markdown of the report.
pub fn markdown(r: &Report) -> String {
    let mut md = String::new();
    md.push_str("# Swell: work-precision report\n\n");
    md.push_str(&format!(
        "Command: `{}` ({:?} run, {:.0} s on a machine with {} hardware threads; every study runs on one thread). \
         Each study names its oracle; errors are against it, costs are wall time on this machine.\n\n",
        r.command, r.size, r.wall_s, r.hardware_threads
    ));
    for (i, s) in r.studies.iter().enumerate() {
        md.push_str(&format!("## {}. {}\n\n", i + 1, s.title));
        md.push_str(&format!("**Oracle:** {}.\n\n", s.oracle));
        for t in &s.tables {
            if !t.caption.is_empty() {
                md.push_str(&format!("*{}*\n\n", t.caption));
            }
            md.push_str(&format!("| {} |\n", t.columns.join(" | ")));
            md.push_str(&format!("|{}\n", " --- |".repeat(t.columns.len())));
            for row in &t.rows {
                md.push_str(&format!("| {} |\n", row.iter().map(cell).collect::<Vec<_>>().join(" | ")));
            }
            md.push('\n');
        }
        for note in &s.notes {
            md.push_str(&format!("{note}\n\n"));
        }
        for (p, file) in s.plots.iter().zip(plot_files(s)) {
            md.push_str(&format!("![{}]({file})\n\n", p.title));
        }
        md.push_str(&format!("(study wall time {:.1} s)\n\n", s.wall_s));
    }
    md.push_str("## Stiff and extreme cases\n\n");
    md.push_str("Each case must be finite and bounded, or a clear error naming the field; never a panic or a NaN.\n\n");
    md.push_str("| case | expected | outcome | detail |\n| --- | --- | --- | --- |\n");
    for c in &r.extremes {
        let (kind, detail) = match &c.outcome {
            Outcome::Bounded(d) => ("finite and bounded", d),
            Outcome::Error(d) => ("clear error", d),
            Outcome::Failed(d) => ("FAILED", d),
            Outcome::Panicked(d) => ("PANICKED", d),
        };
        let expect = match c.expect {
            crate::extremes::Expect::Bounded => "finite and bounded",
            crate::extremes::Expect::Error => "clear error",
        };
        md.push_str(&format!("| {} | {expect} | {kind} | {} |\n", c.name, detail.replace('|', "\\|")));
    }
    let passed = r.extremes.iter().filter(|c| c.passed()).count();
    md.push_str(&format!("\n{passed} of {} cases as expected.\n", r.extremes.len()));
    md
}

/// Writes `report.md`, `report.json` and the PNGs into `out`.
pub fn write(r: &Report, out: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    for s in &r.studies {
        for (p, file) in s.plots.iter().zip(plot_files(s)) {
            plot::draw(p, &out.join(&file)).with_context(|| format!("drawing {file}"))?;
        }
    }
    let json = serde_json::to_string_pretty(r)?;
    std::fs::write(out.join("report.json"), json).with_context(|| format!("writing {}/report.json", out.display()))?;
    std::fs::write(out.join("report.md"), markdown(r))
        .with_context(|| format!("writing {}/report.md", out.display()))?;
    Ok(())
}
