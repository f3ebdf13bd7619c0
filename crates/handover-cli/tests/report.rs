//! Tests of `report.html` and the poses figure without a browser: the run's page is written, is
//! self-contained (no `http:`/`https:`), stays within 3 MB for the default run, and its frames are
//! at most 10 ms apart and include every event instant of events.csv, with the poses of
//! trajectory.csv at the recorded instants, and the object's outline of the scenario (the box,
//! the wedge, the hexagon); `--no-report` and `--no-plots` skip it; a sweep's page
//! lists every row of results.csv with a command that re-runs it to the same result.
#![allow(clippy::unwrap_used)] // helpers of a test file (the lint is allowed in #[test]s)

use assert_cmd::Command;
use serde_json::Value;
use std::path::Path;

fn handover() -> Command {
    Command::cargo_bin("handover").unwrap()
}

fn run(out: &Path, extra: &[&str]) {
    handover()
        .arg("run")
        .args(extra)
        .arg("--out")
        .arg(out)
        .assert()
        .success();
}

/// The page's embedded data.
fn data(page: &str) -> Value {
    let open = r#"<script id="run-data" type="application/json">"#;
    let start = page.find(open).unwrap() + open.len();
    let end = start + page[start..].find("</script>").unwrap();
    serde_json::from_str(&page[start..end]).unwrap()
}

/// A column of the page's frames, decoded as the page decodes it.
fn column(data: &Value, name: &str) -> Vec<Option<f64>> {
    let c = &data["columns"][name];
    let step = c["step"].as_f64().unwrap();
    let delta = c["delta"].as_bool().unwrap();
    let mut n: i64 = 0;
    c["values"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| {
            let k = v.as_i64()?;
            n = if delta { n + k } else { k };
            Some(n as f64 * step)
        })
        .collect()
}

fn csv_rows(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(path).unwrap();
    let header = r.headers().unwrap().iter().map(str::to_owned).collect();
    let rows = r
        .records()
        .map(|x| x.unwrap().iter().map(str::to_owned).collect())
        .collect();
    (header, rows)
}

fn check_report(preset: &str) -> Value {
    let dir = tempfile::tempdir().unwrap();
    run(dir.path(), &["--preset", preset]);
    let bytes = std::fs::read(dir.path().join("report.html")).unwrap();
    assert!(
        bytes.len() <= 3 << 20,
        "{preset}: report.html is {} bytes",
        bytes.len()
    );
    let page = String::from_utf8(bytes).unwrap();
    let lower = page.to_ascii_lowercase();
    assert!(
        !lower.contains("http:") && !lower.contains("https:"),
        "{preset}: a network reference"
    );
    assert!(!lower.contains("<script src") && !lower.contains("<link"));
    let d = data(&page);
    let times: Vec<f64> = column(&d, "t").into_iter().map(Option::unwrap).collect();
    assert_eq!(times.len(), d["frame_count"].as_u64().unwrap() as usize);
    for w in times.windows(2) {
        assert!(w[1] >= w[0], "{preset}: frames out of order at {}", w[0]);
        assert!(
            w[1] - w[0] <= 0.01 + 1e-9,
            "{preset}: frames {} and {} are more than 10 ms apart",
            w[0],
            w[1]
        );
    }
    // Every event instant of events.csv is a frame.
    let (_, events) = csv_rows(&dir.path().join("events.csv"));
    assert!(!events.is_empty());
    for e in &events {
        let t: f64 = e[0].parse().unwrap();
        assert!(
            times.iter().any(|f| (f - t).abs() <= 0.5e-9 + 1e-15),
            "{preset}: no frame at the event {} ({})",
            t,
            e[2]
        );
    }
    // Frames at recorded instants show trajectory.csv's pose to 1e-9.
    let (header, rows) = csv_rows(&dir.path().join("trajectory.csv"));
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let x = column(&d, "x");
    let theta = column(&d, "theta");
    let tip_y_3 = column(&d, "tip_y_3");
    let mut compared = 0;
    for row in rows.iter().step_by(10) {
        let t: f64 = row[0].parse().unwrap();
        // The row frame of this instant (an event frame of the same instant comes after it).
        let Some(k) = times.iter().position(|f| (f - t).abs() <= 0.5e-9 + 1e-15) else {
            continue;
        };
        for (shown, name) in [
            (x[k], "object_x [m]"),
            (theta[k], "object_theta [rad]"),
            (tip_y_3[k], "tip_y_3 [m]"),
        ] {
            let written: f64 = row[col(name)].parse().unwrap();
            assert!(
                (shown.unwrap() - written).abs() <= 0.5e-9 + 1e-15,
                "{preset}: {name} at {t}: {shown:?} against {written}"
            );
        }
        compared += 1;
    }
    assert!(compared * 10 >= rows.len() - 10, "{preset}: {compared}");
    // The poses figure.
    let png = std::fs::read(dir.path().join("poses.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let svg = std::fs::read_to_string(dir.path().join("poses.svg")).unwrap();
    assert!(
        svg.contains("t_0 = 5.500 s") || preset == "one-hand",
        "{preset}"
    );
    // The scene's geometry: the object's outline as summary.json's scenario gives it (its
    // `object.vertices`, or the box of its width and height), and its extent.
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    let object = &summary["scenario"]["object"];
    let vertices: Vec<[f64; 2]> = match object.get("vertices") {
        Some(v) => serde_json::from_value(v.clone()).unwrap(),
        None => {
            let a = 0.5 * object["width"].as_f64().unwrap();
            let b = 0.5 * object["height"].as_f64().unwrap();
            vec![[a, -b], [a, b], [-a, b], [-a, -b]]
        }
    };
    let g = &d["geometry"];
    let drawn: Vec<[f64; 2]> = serde_json::from_value(g["vertices"].clone()).unwrap();
    assert_eq!(drawn, vertices, "{preset}: the drawn outline");
    let extent = |k: usize| {
        let (lo, hi) = vertices
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v[k]), hi.max(v[k]))
            });
        hi - lo
    };
    for (k, key) in ["width", "height"].into_iter().enumerate() {
        let shown = g[key].as_f64().unwrap();
        assert!(
            (shown - extent(k)).abs() <= 1e-15,
            "{preset}: {key} {shown} against the outline's extent {}",
            extent(k)
        );
    }
    d
}

#[test]
fn fig1_report_is_self_contained_small_and_has_every_event_instant() {
    check_report("fig1");
}

#[test]
fn dropped_run_report_has_every_event_instant() {
    check_report("weak-giver-initiated");
}

#[test]
fn one_hand_report_is_written() {
    check_report("one-hand");
}

#[test]
fn wedge_and_hexagon_reports_draw_their_polygons() {
    for (preset, count) in [("wedge", 4), ("hexagon", 6)] {
        let d = check_report(preset);
        assert_eq!(
            d["geometry"]["vertices"].as_array().unwrap().len(),
            count,
            "{preset}"
        );
    }
}

#[test]
fn no_report_and_no_plots_skip_the_report() {
    let dir = tempfile::tempdir().unwrap();
    run(
        dir.path(),
        &[
            "--no-report",
            "--set",
            "timeline.end=1",
            "--preset",
            "one-hand",
        ],
    );
    assert!(!dir.path().join("report.html").exists());
    assert!(dir.path().join("poses.png").exists());
    let dir = tempfile::tempdir().unwrap();
    run(
        dir.path(),
        &[
            "--no-plots",
            "--set",
            "timeline.end=1",
            "--preset",
            "one-hand",
        ],
    );
    assert!(!dir.path().join("report.html").exists());
    assert!(!dir.path().join("poses.png").exists());
}

/// Splits a command the page shows into words (single quotes as the shell reads them).
fn words(command: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut word = String::new();
    let mut quoted = false;
    let mut any = false;
    for c in command.chars() {
        match c {
            '\'' => {
                quoted = !quoted;
                any = true;
            }
            ' ' if !quoted => {
                if any {
                    out.push(std::mem::take(&mut word));
                }
                any = false;
            }
            _ => {
                word.push(c);
                any = true;
            }
        }
    }
    if any {
        out.push(word);
    }
    out
}

fn unescape(text: &str) -> String {
    text.replace("&quot;", "\"")
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&amp;", "&")
}

#[test]
fn sweep_report_lists_every_row_with_a_command_that_reruns_it() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("s.toml");
    std::fs::write(
        &file,
        r#"
name = "s"
base = { preset = "fig1" }
[set]
"timeline.end" = 9.0
[[vary]]
key = "giver.strategy"
values = ["receiver-initiated", "giver-initiated"]
[[vary]]
key = "receiver.load_cap"
values = [0.03, 0.1]
[map]
x = "receiver.load_cap"
y = "giver.strategy"
"#,
    )
    .unwrap();
    let out = dir.path().join("out");
    handover()
        .arg("sweep")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    let page = std::fs::read_to_string(out.join("report.html")).unwrap();
    let lower = page.to_ascii_lowercase();
    assert!(!lower.contains("http:") && !lower.contains("https:"));
    assert!(page.contains("<svg"), "the maps are inline");
    let (header, rows) = csv_rows(&out.join("results.csv"));
    assert_eq!(page.matches("class=\"result-row").count(), rows.len());
    let release = header
        .iter()
        .position(|h| h == "giver_release_time [s]")
        .unwrap();
    let outcome = header.iter().position(|h| h == "outcome").unwrap();
    // Each row's command, taken from the page, re-runs it to the same result.
    for (k, row) in rows.iter().enumerate().skip(1).step_by(2) {
        let marker = format!("data-sample=\"{k}\"");
        let at = page.find(&marker).unwrap();
        let code = &page[at..];
        let start = code.find("<code>").unwrap() + 6;
        let end = code.find("</code>").unwrap();
        let command = unescape(&code[start..end]);
        let w = words(&command);
        assert_eq!(&w[..2], ["handover", "run"], "{command}");
        let single = dir.path().join(format!("row-{k}"));
        run(
            &single,
            &w[2..].iter().map(String::as_str).collect::<Vec<_>>(),
        );
        let s: Value =
            serde_json::from_str(&std::fs::read_to_string(single.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(s["outcome"], row[outcome].as_str(), "{command}");
        let t: Option<f64> = row[release].parse().ok();
        assert_eq!(s["giver_release_time"].as_f64(), t, "{command}");
    }
}
