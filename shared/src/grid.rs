//! Grid geometry: the world split into a rectangle of square cells, each owned by one server.
//!
//! Pure: a grid file (TOML) is parsed and validated into a [`Grid`], and the questions a
//! server asks of it are functions of positions: which cell holds a point
//! ([`Grid::cell_of`]), which cells border a cell ([`Grid::neighbours`]) and who should own a
//! ship now ([`Grid::owner_after`], with hysteresis).
//!
//! Cells are half-open: cell `(x, y)` covers `[x0, x0 + size) x [y0, y0 + size)` with
//! `x0 = origin_x + x * size`, so every point of the grid is in exactly one cell, corners
//! included (a corner point belongs to the cell above and to the right of it).
//!
//! Hysteresis: a ship owned by cell `C` stays with `C` while it is inside `C` grown by `H`
//! metres on every side; once it leaves that box it belongs to the cell that holds it. So a
//! ship changes owner only when it is more than `H` inside a neighbour, and to come back it
//! must go more than `H` inside `C` again: a ship sailing along a boundary within a band of
//! width `2 H` never changes owner. Near a corner the grown box is a square, so a ship that
//! leaves it diagonally goes straight to the diagonal cell (neighbours are the 8 around a
//! cell, and every server links to all of them). A ship outside the grid stays with its
//! owner: there is nobody to hand it to.
//!
//! ```toml
//! [grid]
//! cols = 2
//! rows = 1
//! cell_size_m = 1000.0
//! origin_m = [-1000.0, -500.0]
//! hysteresis_m = 2.0
//! epoch_unix_s = 1767225600.0   # Unix time of world time 0, shared by every cell
//!
//! [[cell]]
//! x = 0
//! y = 0
//! addr = "127.0.0.1:4433"    # where clients connect
//! link = "127.0.0.1:5433"    # where the other servers connect
//! spawn = [-10.0, 0.0, 1.57] # optional: where new players start (x, y, heading)
//! ```

use std::fmt;
use std::path::Path;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// The most cells a grid may have: ship ids carry the cell index in their top 8 bits.
pub const MAX_CELLS: u32 = 256;
/// Bits of a ship id below the cell index.
pub const SHIP_ID_BITS: u32 = 24;

/// A cell's column and row.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct CellId {
    /// Column, from 0 at the west edge.
    pub x: u32,
    /// Row, from 0 at the south edge.
    pub y: u32,
}

impl fmt::Display for CellId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{},{}", self.x, self.y)
    }
}

impl FromStr for CellId {
    type Err = GridError;

    /// Parses `X,Y`.
    fn from_str(s: &str) -> Result<Self, GridError> {
        let bad = || GridError::Field { field: "cell".into(), value: s.into(), reason: "expected X,Y".into() };
        let (x, y) = s.split_once(',').ok_or_else(bad)?;
        Ok(CellId { x: x.trim().parse().map_err(|_| bad())?, y: y.trim().parse().map_err(|_| bad())? })
    }
}

/// Errors from reading a grid file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GridError {
    /// The file could not be read.
    #[error("reading {path}: {reason}")]
    Io {
        /// The file.
        path: String,
        /// The system's message.
        reason: String,
    },
    /// The text is not TOML of the expected shape.
    #[error("{source_name}: {reason}")]
    Parse {
        /// Where the text came from.
        source_name: String,
        /// The parser's message.
        reason: String,
    },
    /// A field has an unusable value.
    #[error("{field} = {value}: {reason}")]
    Field {
        /// The field, e.g. `grid.cell_size_m` or `cell[2].addr`.
        field: String,
        /// Its value as written.
        value: String,
        /// What is wrong with it.
        reason: String,
    },
}

fn field_err(field: impl Into<String>, value: impl fmt::Display, reason: impl Into<String>) -> GridError {
    GridError::Field { field: field.into(), value: value.to_string(), reason: reason.into() }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct GridFile {
    grid: GridHeader,
    #[serde(default)]
    cell: Vec<CellEntry>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct GridHeader {
    cols: u32,
    rows: u32,
    cell_size_m: f64,
    origin_m: [f64; 2],
    hysteresis_m: f64,
    epoch_unix_s: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CellEntry {
    x: u32,
    y: u32,
    addr: String,
    link: String,
    spawn: Option<[f64; 3]>,
}

/// One cell as the grid file describes it.
#[derive(Debug, Clone, PartialEq)]
pub struct CellSpec {
    /// The cell.
    pub id: CellId,
    /// `host:port` that clients connect to.
    pub addr: String,
    /// `host:port` that the other servers connect to (the authenticated server link).
    pub link: String,
    /// Where new players start: `(x, y, heading)`; the cell's centre facing east by default.
    pub spawn: (f64, f64, f64),
}

/// An axis-aligned rectangle `[x0, x1) x [y0, y1)`, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    /// West edge.
    pub x0: f64,
    /// South edge.
    pub y0: f64,
    /// East edge (exclusive).
    pub x1: f64,
    /// North edge (exclusive).
    pub y1: f64,
}

impl Rect {
    /// Whether `(x, y)` is inside (half-open).
    pub fn contains(&self, x: f64, y: f64) -> bool {
        x >= self.x0 && x < self.x1 && y >= self.y0 && y < self.y1
    }

    /// The rectangle grown by `d` on every side.
    pub fn grown(&self, d: f64) -> Rect {
        Rect { x0: self.x0 - d, y0: self.y0 - d, x1: self.x1 + d, y1: self.y1 + d }
    }
}

/// A validated grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// Columns.
    pub cols: u32,
    /// Rows.
    pub rows: u32,
    /// Side of a cell, m.
    pub cell_size_m: f64,
    /// South-west corner of cell (0, 0), m.
    pub origin_m: [f64; 2],
    /// Hysteresis band `H`, m: a ship changes owner only when more than `H` inside another cell.
    pub hysteresis_m: f64,
    /// Unix time (us) of world time 0: every cell's world clock reads `unix_now - epoch`.
    pub epoch_unix_us: i64,
    /// Every cell, in index order (`y * cols + x`).
    pub cells: Vec<CellSpec>,
}

fn check_host_port(field: &str, v: &str) -> Result<(), GridError> {
    let Some((host, port)) = v.rsplit_once(':') else {
        return Err(field_err(field, v, "expected host:port"));
    };
    if host.is_empty() || host.len() > 253 || host.chars().any(|c| c.is_whitespace()) {
        return Err(field_err(field, v, "the host is empty, too long or has spaces"));
    }
    match port.parse::<u16>() {
        Ok(p) if p > 0 => Ok(()),
        _ => Err(field_err(field, v, "the port must be a number in 1..=65535")),
    }
}

impl Grid {
    /// Parses and validates a grid file's text; `source_name` names it in errors.
    pub fn parse(text: &str, source_name: &str) -> Result<Grid, GridError> {
        let file: GridFile = toml::from_str(text)
            .map_err(|e| GridError::Parse { source_name: source_name.into(), reason: e.to_string() })?;
        let h = &file.grid;
        if h.cols == 0 || h.rows == 0 || h.cols.saturating_mul(h.rows) > MAX_CELLS {
            return Err(field_err(
                "grid.cols x grid.rows",
                format!("{} x {}", h.cols, h.rows),
                format!("between 1 and {MAX_CELLS} cells"),
            ));
        }
        if !(h.cell_size_m.is_finite() && h.cell_size_m >= 1.0 && h.cell_size_m <= 1e7) {
            return Err(field_err("grid.cell_size_m", h.cell_size_m, "must be in [1, 1e7] m"));
        }
        for (i, o) in h.origin_m.iter().enumerate() {
            if !(o.is_finite() && o.abs() <= 1e9) {
                return Err(field_err(format!("grid.origin_m[{i}]"), o, "must be finite and within 1e9 m"));
            }
        }
        if !(h.hysteresis_m.is_finite() && h.hysteresis_m >= 0.0 && h.hysteresis_m < h.cell_size_m / 4.0) {
            return Err(field_err("grid.hysteresis_m", h.hysteresis_m, "must be in [0, cell_size_m / 4)"));
        }
        if !(h.epoch_unix_s.is_finite() && h.epoch_unix_s >= 0.0 && h.epoch_unix_s < 1e11) {
            return Err(field_err("grid.epoch_unix_s", h.epoch_unix_s, "must be a Unix time in [0, 1e11) s"));
        }
        let n = (h.cols * h.rows) as usize;
        let mut cells: Vec<Option<CellSpec>> = vec![None; n];
        for (i, c) in file.cell.iter().enumerate() {
            let at = |f: &str| format!("cell[{i}].{f}");
            if c.x >= h.cols {
                return Err(field_err(at("x"), c.x, format!("the grid has {} columns", h.cols)));
            }
            if c.y >= h.rows {
                return Err(field_err(at("y"), c.y, format!("the grid has {} rows", h.rows)));
            }
            check_host_port(&at("addr"), &c.addr)?;
            check_host_port(&at("link"), &c.link)?;
            let id = CellId { x: c.x, y: c.y };
            let bounds = rect(h, id);
            let spawn = match c.spawn {
                Some([x, y, heading]) => {
                    if !(x.is_finite() && y.is_finite() && heading.is_finite() && bounds.contains(x, y)) {
                        return Err(field_err(
                            at("spawn"),
                            format!("[{x}, {y}, {heading}]"),
                            "must be finite and inside the cell",
                        ));
                    }
                    (x, y, heading)
                }
                None => (0.5 * (bounds.x0 + bounds.x1), 0.5 * (bounds.y0 + bounds.y1), 0.0),
            };
            let slot = &mut cells[(c.y * h.cols + c.x) as usize];
            if slot.is_some() {
                return Err(field_err(format!("cell[{i}]"), id, "this cell is listed twice"));
            }
            *slot = Some(CellSpec { id, addr: c.addr.clone(), link: c.link.clone(), spawn });
        }
        let cells = cells
            .into_iter()
            .enumerate()
            .map(|(k, c)| {
                let id = CellId { x: k as u32 % h.cols, y: k as u32 / h.cols };
                c.ok_or_else(|| field_err("cell", id, "no [[cell]] entry owns this cell"))
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Grid {
            cols: h.cols,
            rows: h.rows,
            cell_size_m: h.cell_size_m,
            origin_m: h.origin_m,
            hysteresis_m: h.hysteresis_m,
            epoch_unix_us: (h.epoch_unix_s * 1e6).round() as i64,
            cells,
        })
    }

    /// Reads and validates a grid file.
    pub fn load(path: &Path) -> Result<Grid, GridError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| GridError::Io { path: path.display().to_string(), reason: e.to_string() })?;
        Grid::parse(&text, &path.display().to_string())
    }

    /// A cell's index, `y * cols + x`, if the cell is in the grid.
    pub fn index(&self, id: CellId) -> Option<usize> {
        (id.x < self.cols && id.y < self.rows).then(|| (id.y * self.cols + id.x) as usize)
    }

    /// A cell of the grid.
    pub fn cell(&self, id: CellId) -> Option<&CellSpec> {
        self.index(id).map(|i| &self.cells[i])
    }

    /// A cell's rectangle (for a cell outside the grid, where it would be).
    pub fn bounds(&self, id: CellId) -> Rect {
        let s = self.cell_size_m;
        let (x0, y0) = (self.origin_m[0] + id.x as f64 * s, self.origin_m[1] + id.y as f64 * s);
        Rect { x0, y0, x1: x0 + s, y1: y0 + s }
    }

    /// The cell that holds `(x, y)`; `None` outside the grid or for a non-finite point.
    pub fn cell_of(&self, x: f64, y: f64) -> Option<CellId> {
        let cx = ((x - self.origin_m[0]) / self.cell_size_m).floor();
        let cy = ((y - self.origin_m[1]) / self.cell_size_m).floor();
        let inside = |c: f64, n: u32| c.is_finite() && c >= 0.0 && c < n as f64;
        if !(inside(cx, self.cols) && inside(cy, self.rows)) {
            return None;
        }
        // Rounding at an edge: trust the rectangle test of the cell found, and of its neighbour.
        let id = CellId { x: cx as u32, y: cy as u32 };
        if self.bounds(id).contains(x, y) {
            return Some(id);
        }
        self.neighbours(id).into_iter().find(|n| self.bounds(*n).contains(x, y))
    }

    /// The up to 8 cells around `id` that are in the grid, in index order.
    pub fn neighbours(&self, id: CellId) -> Vec<CellId> {
        let mut out = Vec::with_capacity(8);
        for dy in -1i64..=1 {
            for dx in -1i64..=1 {
                let (x, y) = (id.x as i64 + dx, id.y as i64 + dy);
                if (dx, dy) != (0, 0) && x >= 0 && y >= 0 && x < self.cols as i64 && y < self.rows as i64 {
                    out.push(CellId { x: x as u32, y: y as u32 });
                }
            }
        }
        out
    }

    /// Who should own a ship at `(x, y)` that `current` owns now: `current` while the ship is
    /// inside `current`'s cell grown by the hysteresis band (or outside the grid, or at a
    /// non-finite point), else the cell that holds it.
    pub fn owner_after(&self, current: CellId, x: f64, y: f64) -> CellId {
        if self.bounds(current).grown(self.hysteresis_m).contains(x, y) {
            return current;
        }
        self.cell_of(x, y).unwrap_or(current)
    }

    /// The first ship id of a cell: its index in the top bits, so ids are unique in the grid.
    pub fn first_ship_id(&self, id: CellId) -> Option<u32> {
        self.index(id).map(|i| (i as u32) << SHIP_ID_BITS)
    }
}

fn rect(h: &GridHeader, id: CellId) -> Rect {
    let s = h.cell_size_m;
    let (x0, y0) = (h.origin_m[0] + id.x as f64 * s, h.origin_m[1] + id.y as f64 * s);
    Rect { x0, y0, x1: x0 + s, y1: y0 + s }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn text(cols: u32, rows: u32, h: f64) -> String {
        let mut t = format!(
            "[grid]\ncols = {cols}\nrows = {rows}\ncell_size_m = 100.0\norigin_m = [-100.0, -50.0]\n\
             hysteresis_m = {h}\nepoch_unix_s = 1767225600.0\n"
        );
        for y in 0..rows {
            for x in 0..cols {
                let p = 4000 + y * cols + x;
                t += &format!(
                    "[[cell]]\nx = {x}\ny = {y}\naddr = \"127.0.0.1:{p}\"\nlink = \"localhost:{}\"\n",
                    p + 100
                );
            }
        }
        t
    }

    fn grid(cols: u32, rows: u32, h: f64) -> Grid {
        Grid::parse(&text(cols, rows, h), "test").expect("valid grid")
    }

    #[test]
    fn parses_and_locates_points() {
        let g = grid(2, 2, 5.0);
        assert_eq!(g.cells.len(), 4);
        assert_eq!(g.epoch_unix_us, 1_767_225_600_000_000);
        assert_eq!(g.cell_of(-100.0, -50.0), Some(CellId { x: 0, y: 0 }));
        assert_eq!(g.cell_of(-0.001, 49.999), Some(CellId { x: 0, y: 0 }));
        // Half-open: the shared edge and the shared corner belong to the upper-right cell.
        assert_eq!(g.cell_of(0.0, 0.0), Some(CellId { x: 1, y: 0 }));
        assert_eq!(g.cell_of(0.0, 50.0), Some(CellId { x: 1, y: 1 }));
        assert_eq!(g.cell_of(-1.0, 50.0), Some(CellId { x: 0, y: 1 }));
        assert_eq!(g.cell_of(100.0, 0.0), None, "east edge is outside");
        assert_eq!(g.cell_of(f64::NAN, 0.0), None);
        assert_eq!(g.cell_of(f64::INFINITY, 0.0), None);
        assert_eq!(g.cell(CellId { x: 1, y: 1 }).unwrap().addr, "127.0.0.1:4003");
        assert_eq!(g.first_ship_id(CellId { x: 1, y: 1 }), Some(3 << 24));
    }

    #[test]
    fn every_point_has_exactly_one_cell() {
        let g = grid(3, 2, 1.0);
        for i in 0..=640 {
            for j in 0..=420 {
                let (x, y) = (-105.0 + i as f64 * 0.5, -55.0 + j as f64 * 0.5);
                let holders = (0..g.cells.len()).filter(|&k| g.bounds(g.cells[k].id).contains(x, y)).count();
                let expect = usize::from((-100.0..200.0).contains(&x) && (-50.0..150.0).contains(&y));
                assert_eq!(holders, expect, "({x}, {y})");
                assert_eq!(g.cell_of(x, y).is_some(), expect == 1, "({x}, {y})");
            }
        }
    }

    #[test]
    fn neighbours_at_edges_and_corners() {
        let g = grid(3, 3, 1.0);
        let n = |x, y| g.neighbours(CellId { x, y }).len();
        assert_eq!((n(0, 0), n(1, 0), n(1, 1), n(2, 2)), (3, 5, 8, 3));
        assert!(!g.neighbours(CellId { x: 1, y: 1 }).contains(&CellId { x: 1, y: 1 }));
        assert_eq!(grid(1, 1, 0.0).neighbours(CellId { x: 0, y: 0 }), vec![]);
    }

    #[test]
    fn hysteresis_band_prevents_bouncing() {
        let g = grid(2, 1, 5.0);
        let (a, b) = (CellId { x: 0, y: 0 }, CellId { x: 1, y: 0 });
        // Boundary at x = 0. Owned by a: stays until more than 5 m inside b.
        assert_eq!(g.owner_after(a, 4.999, 0.0), a);
        assert_eq!(g.owner_after(a, 5.0, 0.0), b);
        // Owned by b: stays until more than 5 m inside a (x < -5).
        assert_eq!(g.owner_after(b, -5.0, 0.0), b);
        assert_eq!(g.owner_after(b, -5.001, 0.0), a);
        // A ship weaving in the band never changes owner.
        let mut owner = a;
        let mut changes = 0;
        for k in 0..1000 {
            let x = 4.9 * (k as f64 * 0.1).sin();
            let next = g.owner_after(owner, x, 10.0);
            changes += usize::from(next != owner);
            owner = next;
        }
        assert_eq!(changes, 0);
        // Outside the grid, and at a non-finite point, nobody takes the ship.
        assert_eq!(g.owner_after(b, 500.0, 0.0), b);
        assert_eq!(g.owner_after(a, f64::NAN, 0.0), a);
    }

    #[test]
    fn corners_hand_to_the_diagonal_cell() {
        let g = grid(2, 2, 5.0);
        let (a, d) = (CellId { x: 0, y: 0 }, CellId { x: 1, y: 1 });
        // Corner at (0, 50). Just past the band diagonally: the diagonal cell.
        assert_eq!(g.owner_after(a, 5.5, 55.5), d);
        // Inside the grown box (even diagonally at 4.9, 54.9): still a.
        assert_eq!(g.owner_after(a, 4.9, 54.9), a);
        // Past the band in x only, within it in y: the cell that holds the point.
        assert_eq!(g.owner_after(a, 6.0, 51.0), d);
        assert_eq!(g.owner_after(a, 6.0, 49.0), CellId { x: 1, y: 0 });
        // And back from the diagonal cell only past its band.
        assert_eq!(g.owner_after(d, -4.9, 45.1), d);
        assert_eq!(g.owner_after(d, -5.1, 44.9), a);
    }

    #[test]
    fn the_compose_grid_file_parses() {
        let g = Grid::parse(include_str!("../../docker/grid-2x2.toml"), "docker/grid-2x2.toml").expect("valid");
        assert_eq!((g.cols, g.rows, g.cells.len()), (2, 2, 4));
        assert_eq!(g.cell(CellId { x: 1, y: 1 }).unwrap().link, "cell-1-1:5433");
    }

    #[test]
    fn errors_name_the_field_and_value() {
        let err = |t: String| Grid::parse(&t, "test").unwrap_err().to_string();
        let e = err(text(2, 1, 5.0).replace("cell_size_m = 100.0", "cell_size_m = -3.0"));
        assert!(e.contains("grid.cell_size_m") && e.contains("-3"), "{e}");
        let e = err(text(2, 1, 5.0).replace("cell_size_m = 100.0", "cell_size_m = nan"));
        assert!(e.contains("grid.cell_size_m") && e.contains("NaN"), "{e}");
        let e = err(text(2, 1, 30.0));
        assert!(e.contains("grid.hysteresis_m") && e.contains("30"), "{e}");
        let e = err(text(2, 1, 1.0).replace("127.0.0.1:4001", "127.0.0.1:99999"));
        assert!(e.contains("cell[1].addr") && e.contains("99999"), "{e}");
        let e = err(text(2, 1, 1.0).replace("localhost:4100", "nohost"));
        assert!(e.contains("cell[0].link") && e.contains("nohost"), "{e}");
        let e = err(text(2, 1, 1.0).replace("x = 1", "x = 0"));
        assert!(e.contains("listed twice") && e.contains("0,0"), "{e}");
        let e = err(text(2, 1, 1.0).replace("x = 1", "x = 7"));
        assert!(e.contains("cell[1].x") && e.contains('7'), "{e}");
        let e = err(text(2, 2, 1.0).replace("[[cell]]\nx = 1\ny = 1", "[[cellx]]\nx = 1\ny = 1"));
        assert!(e.contains("cellx") || e.contains("unknown"), "{e}");
        let e = err(text(2, 1, 1.0).replace("x = 1\ny = 0\naddr", "x = 1\ny = 0\nspawn = [500.0, 0.0, 0.0]\naddr"));
        assert!(e.contains("cell[1].spawn") && e.contains("500"), "{e}");
        let missing = text(2, 1, 1.0);
        let cut = &missing[..missing.rfind("[[cell]]").unwrap()];
        let e = err(cut.to_string());
        assert!(e.contains("1,0") && e.contains("no [[cell]]"), "{e}");
        let e = err(text(20, 20, 1.0));
        assert!(e.contains("400") || e.contains("20 x 20"), "{e}");
        assert!("3;4".parse::<CellId>().is_err() && " 3, 4".parse::<CellId>().unwrap() == CellId { x: 3, y: 4 });
    }
}
