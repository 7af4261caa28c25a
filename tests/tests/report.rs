//! `swell-report`: the extreme-case suite, every study at its tiny size (each checked for
//! the behaviour it is there to show), and the report writer's files.

mod util;

use serde_json::Value;
use swell_tests::extremes::{self, Expect, Outcome};
use swell_tests::report::{self, Options, Report};
use swell_tests::study::{Size, Study, Table};

/// The column `name` of `table` as numbers (`None` for text such as "unstable").
fn column(table: &Table, name: &str) -> Vec<Option<f64>> {
    let i = table
        .columns
        .iter()
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("no column {name:?} in {:?}", table.columns));
    table.rows.iter().map(|r| r[i].as_f64()).collect()
}

/// Rows of `table` whose column `key` equals `value`.
fn rows_where<'a>(table: &'a Table, key: &str, value: &Value) -> Vec<&'a Vec<Value>> {
    let i = table.columns.iter().position(|c| c == key).expect("key column");
    table.rows.iter().filter(|r| &r[i] == value).collect()
}

fn study<'a>(r: &'a Report, id: &str) -> &'a Study {
    r.studies.iter().find(|s| s.id == id).unwrap_or_else(|| panic!("no study {id}"))
}

#[test]
fn every_extreme_case_is_bounded_or_a_clear_error() {
    let rows = extremes::run(&util::workspace_root().join("scenes"));
    for wanted in [
        "wind 0",
        "wind 75",
        "fetch 1 m",
        "fetch 1e7",
        "gamma 1",
        "gamma 20",
        "depth 0.3",
        "past folding",
        "eWave dt 0",
        "eWave dt 10",
        "tick 0.5 Hz",
        "1e9 s",
        "grid corner",
        "NaN in a scene",
        "infinity in a scene",
        "NaN in a network",
        "infinity in a network",
    ] {
        assert!(rows.iter().any(|r| r.name.contains(wanted)), "the suite has no case for {wanted:?}");
    }
    for r in &rows {
        eprintln!("{}: {:?}", r.name, r.outcome);
        assert!(!matches!(r.outcome, Outcome::Panicked(_)), "{} panicked: {:?}", r.name, r.outcome);
        assert!(r.passed(), "{}: expected {:?}, got {:?}", r.name, r.expect, r.outcome);
        if let Outcome::Error(m) = &r.outcome {
            assert_eq!(r.expect, Expect::Error);
            assert!(!m.is_empty());
        }
    }
}

#[test]
fn tiny_report_end_to_end() {
    let out = util::temp_dir("report-tiny");
    let opts = Options {
        size: Size::Tiny,
        out: out.to_path_buf(),
        scenes: util::workspace_root().join("scenes"),
        client: Some(util::bin("swell-client")),
        command: "test".into(),
    };
    let r = report::run(&opts).expect("the report runs");
    report::write(&r, &out).expect("the report is written");

    // Files: the JSON parses and holds every study, the markdown has a section and a plot per
    // study, and every PNG decodes at the plot size.
    let json: Value = serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(json["studies"].as_array().map(Vec::len), Some(8), "report.json studies");
    assert_eq!(json["extremes"].as_array().map(Vec::len), Some(r.extremes.len()));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    for (i, s) in r.studies.iter().enumerate() {
        assert!(md.contains(&format!("## {}. {}", i + 1, s.title)), "report.md lacks the section of {}", s.id);
        assert!(md.contains(&format!("**Oracle:** {}", s.oracle)), "report.md does not name the oracle of {}", s.id);
        assert!(!s.tables.is_empty() && s.tables.iter().all(|t| !t.rows.is_empty()), "{}: empty table", s.id);
        assert!(!s.plots.is_empty(), "{}: no plot", s.id);
        for file in report::plot_files(s) {
            assert!(md.contains(&format!("]({file})")), "report.md does not embed {file}");
            let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(out.join(&file)).unwrap()));
            let mut reader = decoder.read_info().unwrap_or_else(|e| panic!("{file}: {e}"));
            let mut buf = vec![0; reader.output_buffer_size()];
            let info = reader.next_frame(&mut buf).unwrap_or_else(|e| panic!("{file}: {e}"));
            assert_eq!((info.width, info.height), swell_tests::plot::SIZE, "{file}");
            // Not a blank canvas: lines and text put many colours on it.
            let distinct: std::collections::HashSet<&[u8]> = buf.chunks(3).collect();
            assert!(distinct.len() > 20, "{file} has {} colours: nothing drawn", distinct.len());
        }
    }
    assert!(md.contains("## Stiff and extreme cases"));
    assert!(r.extremes.iter().all(|c| c.passed()), "{:?}", r.extremes);

    // 1. Sea: a larger N reconstructs better; more bands truncate less.
    let sea = &study(&r, "study1_sea").tables[0];
    let four = rows_where(sea, "bands", &Value::from(4));
    let one = rows_where(sea, "bands", &Value::from(1));
    let rms = |rows: &[&Vec<Value>], c: usize| rows.iter().map(|r| r[c].as_f64().unwrap()).collect::<Vec<_>>();
    let (bl, tr) = (3, 7); // bilinear RMS, truncation RMS
    assert!(rms(&four, bl)[1] < rms(&four, bl)[0], "N 64 does not beat N 32: {four:?}");
    assert!(rms(&four, tr)[0] < 0.1 * rms(&one, tr)[0], "4 bands do not truncate less than 1: {sea:?}");

    // 2. Queries: eight fixed-point iterations or Newton beat one iteration at low choppiness.
    let q = &study(&r, "study2_queries").tables[0];
    let low = rows_where(q, "choppiness", &Value::from("low"));
    let err = |name: &str| {
        let row = low.iter().find(|r| r[2] == name).expect(name);
        row[4].as_f64().unwrap()
    };
    assert!(err("newton (robust)") < 0.5 * err("fixed point x1"), "{low:?}");
    assert!(err("fixed point x8") < 0.5 * err("fixed point x1"), "{low:?}");

    // 3. Buoyancy: the force method is unbounded at 0.5 Hz, the plane fit bounded everywhere.
    let ticks = &study(&r, "study3_buoyancy").tables[1];
    for row in &ticks.rows {
        let (hz, method, bounded) = (row[0].as_f64().unwrap(), row[1].as_str().unwrap(), row[2].as_bool().unwrap());
        if method == "plane fit + spring" {
            assert!(bounded, "the plane fit was unbounded at {hz} Hz");
        } else if hz == 0.5 {
            assert!(!bounded, "the force method stayed bounded at 0.5 Hz: the comparison shows nothing");
        }
    }

    // 4. eWave exact at every step; both explicit baselines unstable at 10 s.
    let ew = &study(&r, "study4_ewave").tables[0];
    assert!(column(ew, "eWave error").iter().all(|e| e.is_some_and(|e| e < 1e-9)), "{ew:?}");
    let last = ew.rows.last().unwrap();
    assert_eq!(last[0].as_f64(), Some(10.0));
    assert_eq!(last[4], Value::from("unstable"), "iWave-style at dt 10 s: {last:?}");
    assert_eq!(last[6], Value::from("unstable"), "leapfrog at dt 10 s: {last:?}");
    assert!(
        ew.rows[0][4].as_f64().is_some_and(|e| e < 0.1),
        "iWave-style at dt 0.1 s should be stable: {:?}",
        ew.rows[0]
    );

    // 5. Spring: bounded at any step, exact for a held target; Euler diverges at w dt = 6.7.
    // REPORT.md "5. The spring": the closed-form spring errs 3.9 cm at 10 Hz and 23 cm at 1 s
    // steps (deterministic: the same two rows are in the tiny run). Bounded within 10% each
    // side, which covers the two significant digits of the documented figures.
    let sp = &study(&r, "study5_spring").tables[0];
    eprintln!("spring: {sp:?}");
    let closed = column(sp, "closed form m");
    assert_eq!(column(sp, "dt s"), [Some(0.1), Some(1.0)], "{sp:?}");
    for (got, documented) in closed.iter().zip([0.039, 0.23]) {
        let got = got.expect("a number");
        assert!((got / documented - 1.0).abs() < 0.1, "spring error {got} m, documented {documented} m: {sp:?}");
    }
    assert!(column(sp, "held-target step response m").iter().all(|e| e.is_some_and(|e| e < 1e-12)), "{sp:?}");
    assert_eq!(sp.rows.last().unwrap()[3], Value::from("unstable"), "{sp:?}");

    // 6. Time: Swell's phases stay within 1e-14 turns at 1e9 s, f32 radians are lost.
    let tm = &study(&r, "study6_time").tables[0];
    let late = tm.rows.last().unwrap();
    assert!(late[0].as_f64().unwrap() > 1e9);
    assert!(late[5].as_f64().unwrap() < 1e-14, "turns at 1e9 s: {late:?}");
    assert!(late[1].as_f64().unwrap() > 0.1, "f32 radians at 1e9 s: {late:?}");

    // 7. Clock sync: a clean link gives sub-0.1 ms offsets; jitter costs more. (The rows
    // REPORT.md quotes are checked at the full run's size in `clock_rows_of_the_report`.)
    let ck = &study(&r, "study7_clock").tables[0];
    let max_err = column(ck, "max error ms");
    assert!(max_err[0].unwrap() < 0.1, "clean link: {:?}", ck.rows[0]);
    assert!(max_err.iter().all(|e| e.is_some_and(|e| e < 10.0)), "{ck:?}");

    // 8. GPU: an adapter was found and the cascades agree (the client's tests hold the bound).
    let gpu = study(&r, "study8_gpu");
    assert!(gpu.notes.iter().any(|n| n.starts_with("Adapter:")), "no adapter: {:?}", gpu.notes);
    let agreement = column(&gpu.tables[0], "max |GPU - CPU| m");
    assert!(!agreement.is_empty() && agreement.iter().all(|e| e.is_some_and(|e| e < 1e-3)), "{:?}", gpu.tables[0]);
    // And time per pass, from the client's timestamp queries (lavapipe has them).
    let passes = gpu.tables.iter().find(|t| t.caption.starts_with("GPU time per pass")).expect("a per-pass table");
    if gpu.notes.iter().any(|n| n.contains("llvmpipe")) {
        for pass in ["sea compute", "sea draw"] {
            let row = rows_where(passes, "pass", &serde_json::json!(pass));
            assert!(row.len() == 1 && row[0][1].as_f64().is_some_and(|ms| ms > 0.0), "{pass}: {passes:?}");
        }
    }
}

/// REPORT.md "7. Clock sync" (50 ms latency each way, 10 Hz pings, 60 s, max error over
/// the last 30 s, four seeds pooled as the full run pools them): 0 on a clean link, 0.9 ms
/// at 20 ms jitter, 2.0 ms at 100 ms, 5.6 ms at 200 ms, 1.75 ms at 100 ms with 5% loss and
/// 12 ms at 100 ms with 80% loss each way. The simulation is deterministic (seeded link,
/// virtual time), so each row reproduces exactly: each is bounded within 10% either side of
/// its documented figure (two significant digits), and the clean link at exactly 0.
#[test]
fn clock_rows_of_the_report() {
    let rows = [
        (0.0, 0.0, 0.0),
        (20.0, 0.0, 0.9),
        (100.0, 0.0, 2.0),
        (200.0, 0.0, 5.6),
        (100.0, 0.05, 1.75),
        (100.0, 0.8, 12.0),
    ];
    for (jitter_ms, loss, documented_ms) in rows {
        let max_ms = (0..4)
            .map(|s| swell_tests::clock_study::simulate((jitter_ms * 1e3) as i64, loss, 60.0, 0xc10c_0007 + s).1 / 1e3)
            .fold(0.0f64, f64::max);
        eprintln!("jitter {jitter_ms} ms, loss {loss}: max error {max_ms:.4} ms (documented {documented_ms} ms)");
        if documented_ms == 0.0 {
            assert_eq!(max_ms, 0.0, "a clean link: {max_ms} ms");
        } else {
            assert!(
                (max_ms / documented_ms - 1.0).abs() < 0.1,
                "jitter {jitter_ms} ms, loss {loss}: max error {max_ms} ms, documented {documented_ms} ms"
            );
        }
    }
}

#[test]
fn the_report_needs_an_output_folder() {
    let o = util::run("swell-report", &["--quick"]);
    assert!(!o.status.success());
    assert!(util::stderr(&o).contains("--out"), "{}", util::stderr(&o));
}

/// `swell-report replication` at a small size: every snapshot that arrives decodes to what
/// was sent, the packed states stay under the 4-byte target, the interest choice keeps
/// within its staleness bound, and the client's poses agree with the server's.
#[test]
fn replication_report_at_a_small_size() {
    let args = swell_tests::replication::ReplicationArgs {
        scene: util::workspace_root().join("scenes/fleet.toml"),
        ships: 150,
        clients: 4,
        seconds: 3.0,
        tick_hz: 10.0,
        loss: 0.1,
        ack_delay_ticks: 2,
        max_datagram: 1_200,
        converged_s: 1.5,
    };
    let r = swell_tests::replication::run(&args).unwrap();
    let codec = &r["codec"];
    assert_eq!(codec["decode_errors"], 0, "{r}");
    let per_ship = codec["bytes_per_ship_update_mean"].as_f64().unwrap();
    assert!(per_ship > 0.5 && per_ship < 4.0, "{per_ship} bytes a ship update: {r}");
    assert!(codec["horizontal_quantisation_err_max_m"].as_f64().unwrap() <= 0.5 / 128.0 * 2f64.sqrt() + 1e-9, "{r}");
    let i = &r["interest"];
    assert!(i["in_view_mean"].as_f64().unwrap() > 50.0, "{r}");
    let bound = i["staleness_bound_ticks"].as_i64().expect("a bound");
    assert!(i["staleness_max_ticks"].as_i64().unwrap() <= bound, "{r}");
    // The client's poses on its own sea, from 1.5 s after a ship came into view: the issue's
    // bounds at 10 Hz.
    let p = &r["pose"];
    assert!(p["checks"].as_u64().unwrap() > 1_000, "{r}");
    assert!(p["heave_err_max_m"].as_f64().unwrap() <= 0.01, "{r}");
    assert!(p["pitch_roll_err_max_rad"].as_f64().unwrap() <= 0.002, "{r}");
    assert!(p["horizontal_err_max_m"].as_f64().unwrap() <= 0.05, "{r}");
}
