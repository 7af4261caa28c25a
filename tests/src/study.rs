//! The shape every study of the report takes: a table, a plot of error against cost, the
//! oracle it was measured against, and notes; all serialisable, so `report.json` and
//! `report.md` carry the same numbers.

use serde::Serialize;
use serde_json::Value;

/// How big a run is: `--quick` (under a minute on two cores) or the full run the docs quote.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Size {
    /// Small sizes, few points: a smoke run of every study.
    Quick,
    /// The sizes the figures in the docs come from.
    Full,
    /// The smallest sizes that exercise every code path (for tests in the dev profile).
    Tiny,
}

impl Size {
    /// Picks one of three values by size.
    pub fn pick<T>(self, tiny: T, quick: T, full: T) -> T {
        match self {
            Size::Tiny => tiny,
            Size::Quick => quick,
            Size::Full => full,
        }
    }
}

/// One line of a plot.
#[derive(Debug, Clone, Serialize)]
pub struct Series {
    /// Legend label.
    pub name: String,
    /// `(x, y)` points, in order along the line.
    pub points: Vec<(f64, f64)>,
}

/// A plot of one study.
#[derive(Debug, Clone, Serialize)]
pub struct Plot {
    /// Title drawn above the plot.
    pub title: String,
    /// X axis label (with unit).
    pub x_label: String,
    /// Y axis label (with unit).
    pub y_label: String,
    /// Logarithmic x axis.
    pub log_x: bool,
    /// Logarithmic y axis.
    pub log_y: bool,
    /// The lines.
    pub series: Vec<Series>,
}

/// A table: column names and rows of JSON values (numbers, strings, booleans).
#[derive(Debug, Clone, Serialize)]
pub struct Table {
    /// Optional caption above the table.
    pub caption: String,
    /// Column names.
    pub columns: Vec<String>,
    /// Rows, each as long as `columns`.
    pub rows: Vec<Vec<Value>>,
}

impl Table {
    /// An empty table with these columns.
    pub fn new(caption: &str, columns: &[&str]) -> Self {
        Table { caption: caption.into(), columns: columns.iter().map(|c| c.to_string()).collect(), rows: Vec::new() }
    }

    /// Appends a row (must have one value per column).
    pub fn push(&mut self, row: Vec<Value>) {
        debug_assert_eq!(row.len(), self.columns.len(), "row width of table {:?}", self.caption);
        self.rows.push(row);
    }
}

/// One study of the report.
#[derive(Debug, Clone, Serialize)]
pub struct Study {
    /// Short id, also the PNG's file stem (`study1_sea`).
    pub id: String,
    /// Section title.
    pub title: String,
    /// What the method is measured against.
    pub oracle: String,
    /// What was measured and how, and what the numbers show.
    pub notes: Vec<String>,
    /// The tables (the first is the main one).
    pub tables: Vec<Table>,
    /// The plots (the first is error against cost); PNG `{id}.png`, then `{id}_2.png`, ...
    pub plots: Vec<Plot>,
    /// Wall time the study took, s.
    pub wall_s: f64,
}

impl Study {
    /// A study with no tables yet.
    pub fn new(id: &str, title: &str, oracle: &str) -> Self {
        Study {
            id: id.into(),
            title: title.into(),
            oracle: oracle.into(),
            notes: Vec::new(),
            tables: Vec::new(),
            plots: Vec::new(),
            wall_s: 0.0,
        }
    }
}

/// A finite number as JSON, or `null` for NaN and infinities (JSON has neither).
pub fn num(x: f64) -> Value {
    serde_json::Number::from_f64(x).map(Value::Number).unwrap_or(Value::Null)
}

/// A deterministic stream of uniform numbers in `[0, 1)` (SplitMix64 through shared's hash).
#[derive(Debug, Clone)]
pub struct Draws(u64);

impl Draws {
    /// A stream seeded by `seed`.
    pub fn new(seed: u64) -> Self {
        Draws(seed)
    }

    /// The next number in `[0, 1)`.
    pub fn next_unit(&mut self) -> f64 {
        self.0 = swell_shared::hash::mix64(self.0);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    /// `count` points uniform in the square `[-half, half]^2`.
    pub fn points(&mut self, count: usize, half: f64) -> Vec<[f64; 2]> {
        (0..count).map(|_| [(2.0 * self.next_unit() - 1.0) * half, (2.0 * self.next_unit() - 1.0) * half]).collect()
    }
}

/// Root mean square and maximum of absolute errors.
pub fn rms_max(errors: impl IntoIterator<Item = f64>) -> (f64, f64) {
    let (mut s2, mut max, mut n) = (0.0f64, 0.0f64, 0usize);
    for e in errors {
        s2 += e * e;
        max = max.max(e.abs());
        n += 1;
    }
    if n == 0 {
        (f64::NAN, f64::NAN)
    } else {
        ((s2 / n as f64).sqrt(), max)
    }
}

/// Seconds per call of `f`: the fastest of five batches, each filling `min_s / 5` (and at
/// least `min_calls` calls). The minimum is the figure least disturbed by other work on a
/// shared machine.
pub fn time_per_call(min_s: f64, min_calls: usize, mut f: impl FnMut()) -> f64 {
    f(); // warm caches and lazy setup
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let start = std::time::Instant::now();
        let mut calls = 0usize;
        while calls < min_calls.max(1) || start.elapsed().as_secs_f64() < min_s / 5.0 {
            f();
            calls += 1;
        }
        best = best.min(start.elapsed().as_secs_f64() / calls as f64);
    }
    best
}
