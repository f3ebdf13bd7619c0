//! `handover live` end to end: the binary starts on a free loopback port and prints its address,
//! serves the page and the report's drawing code, refuses foreign hosts, runs a scripted try over
//! its WebSocket (a load ramp like the robot receiver's, sent as the states come) to the outcome
//! `handed_over`, answers bad messages with errors, saves the try as a recording that `handover
//! run` replays to the same outcome, and stops cleanly on Ctrl-C (SIGINT), closing open tries.
#![allow(clippy::unwrap_used)] // helpers of a test file (the lint is allowed in #[test]s)

use futures_util::{SinkExt, StreamExt};
use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use tokio_tungstenite::tungstenite::Message;

/// The server, stopped (killed) if a test fails before stopping it.
struct Server {
    child: Child,
    address: String,
    stdout: BufReader<std::process::ChildStdout>,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn start_server() -> Server {
    let mut child = Command::new(env!("CARGO_BIN_EXE_handover"))
        .args(["live", "--port", "0"])
        .stdout(Stdio::piped())
        // The server writes nothing to stderr unless something goes wrong (a panic in a try's
        // task, say): then it reaches the test's output as it happens, and no pipe can fill.
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    stdout.read_line(&mut line).unwrap();
    let address = line
        .split("http://")
        .nth(1)
        .and_then(|r| r.split('/').next())
        .unwrap_or_else(|| panic!("no address in {line:?}"))
        .to_owned();
    assert!(address.starts_with("127.0.0.1:"), "{line}");
    Server {
        child,
        address,
        stdout,
    }
}

/// A plain HTTP/1.1 GET: (status, body).
fn get(address: &str, path: &str, host: &str) -> (u16, String) {
    let mut s = TcpStream::connect(address).unwrap();
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut text = String::new();
    s.read_to_string(&mut text).unwrap();
    let status = text[9..12].parse().unwrap();
    let body = text
        .split_once("\r\n\r\n")
        .map_or("", |(_, b)| b)
        .to_owned();
    (status, body)
}

/// The robot receiver's ramp μ_r = 0.16 kg/s from t_start = 6.5 s until 7.1 s (past the giver's
/// release), then eased to the object's 0.08 kg by 7.4 s [kg].
fn robot_like_load(t: f64) -> f64 {
    if t < 7.1 {
        (0.16 * (t - 6.5)).max(0.0)
    } else {
        let peak = 0.16 * 0.6;
        peak + (0.08 - peak) * ((t - 7.1) / 0.3).min(1.0)
    }
}

type Socket =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

async fn next_json(ws: &mut Socket) -> Value {
    loop {
        match tokio::time::timeout(Duration::from_secs(20), ws.next()).await {
            Ok(Some(Ok(Message::Text(t)))) => return serde_json::from_str(t.as_str()).unwrap(),
            Ok(Some(Ok(Message::Close(frame)))) => {
                return json!({"type": "closed", "frame": format!("{frame:?}")})
            }
            Ok(Some(Ok(_))) => continue,
            other => panic!("no message: {other:?}"),
        }
    }
}

async fn send(ws: &mut Socket, v: Value) {
    ws.send(Message::Text(v.to_string().into())).await.unwrap();
}

/// Waits for the first message of `kind`, returning it and the `state` messages before it.
async fn until(ws: &mut Socket, kind: &str) -> (Value, Vec<Value>) {
    let mut states = Vec::new();
    loop {
        let m = next_json(ws).await;
        if m["type"] == kind {
            return (m, states);
        }
        if m["type"] == "state" {
            states.push(m);
        }
    }
}

#[tokio::test(flavor = "current_thread")]
async fn a_scripted_try_hands_over_saves_replays_and_the_server_stops_cleanly() {
    let mut server = start_server();
    let address = server.address.clone();

    // The page, and the report's drawing code it draws with.
    let (status, page) = get(&address, "/", &address);
    assert_eq!(status, 200);
    assert!(page.contains("<svg id=\"scene\"") && page.contains("src=\"report.js\""));
    let (status, script) = get(&address, "/report.js", &address);
    assert_eq!(status, 200);
    assert!(script.contains("function HandoverScene("));
    let (status, _) = get(&address, "/live.js", &address);
    assert_eq!(status, 200);
    // A page from elsewhere reaching the port by another name (DNS rebinding) is refused.
    assert_eq!(get(&address, "/", "evil.example:80").0, 403);

    let url = format!("ws://{address}/ws");
    let (mut ws, _) = tokio_tungstenite::connect_async(url.as_str())
        .await
        .unwrap();
    let hello = next_json(&mut ws).await;
    assert_eq!(hello["type"], "hello");
    let presets: Vec<&str> = hello["presets"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    assert!(
        presets.contains(&"fig1") && !presets.contains(&"one-hand"),
        "{presets:?}"
    );

    // Bad messages: an error each, and the connection goes on.
    for bad in [
        "not json",
        r#"{"type":"command","load":-1}"#,
        r#"{"type":"start","preset":"nope"}"#,
    ] {
        ws.send(Message::Text(bad.into())).await.unwrap();
        let (e, _) = until(&mut ws, "error").await;
        assert!(e["message"].as_str().unwrap().len() > 10, "{e}");
    }
    ws.send(Message::Binary(vec![1, 2, 3].into()))
        .await
        .unwrap();
    let (e, _) = until(&mut ws, "error").await;
    assert!(e["message"].as_str().unwrap().contains("binary"), "{e}");

    // The try: fig1 with the proposed giver, at 4x, from the receiver's contact on; the load
    // follows the simulated time of each state, the grip f_init + 50 m as Algorithm 2's.
    let speed = 4.0;
    send(
        &mut ws,
        json!({"type": "start", "preset": "fig1", "giver": "receiver-initiated", "speed": speed}),
    )
    .await;
    let (scene, _) = until(&mut ws, "scene").await;
    assert_eq!(scene["settings"]["giver"], "receiver-initiated");
    assert!(scene["geometry"]["bases"].as_array().unwrap().len() == 4);
    // The object's outline, as report.html's scene draws it: fig1's box of width × height.
    let g = &scene["geometry"];
    let (a, b) = (
        0.5 * g["width"].as_f64().unwrap(),
        0.5 * g["height"].as_f64().unwrap(),
    );
    let outline: Vec<[f64; 2]> = serde_json::from_value(g["vertices"].clone()).unwrap();
    assert_eq!(outline, vec![[a, -b], [a, b], [-a, b], [-a, -b]]);
    send(&mut ws, json!({"type": "skip"})).await;
    let wall = Instant::now();
    let (mut times, mut states) = (Vec::new(), 0);
    let outcome = loop {
        let m = next_json(&mut ws).await;
        match m["type"].as_str().unwrap() {
            "state" => {
                let t = m["t"].as_f64().unwrap();
                times.push(t);
                states += 1;
                assert_eq!(m["frame"]["chain"].as_array().unwrap().len(), 4);
                let load = robot_like_load(t + 0.02);
                send(
                    &mut ws,
                    json!({"type": "command", "load": load, "grip_force": 0.5 + 50.0 * load}),
                )
                .await;
            }
            "outcome" => break m,
            "error" => panic!("{m}"),
            _ => {}
        }
    };
    let elapsed = wall.elapsed().as_secs_f64();
    assert_eq!(outcome["outcome"], "handed_over", "{outcome}");
    let release = outcome["giver_release_time"].as_f64().unwrap();
    // After the ramp passes the object's weight (7.0 s), within the lag of a command sent on
    // a state (80 ms of simulated time at 4x, more on a busy machine).
    assert!((7.0..7.6).contains(&release), "{release}");
    assert!(
        times.windows(2).all(|w| w[1] >= w[0]),
        "times never go back"
    );
    // 6.5 s from the contact to the end at 4x: 1.6 s of wall-clock time at least, and states at
    // about 50 a second of wall-clock time.
    assert!(elapsed >= (12.0 - 5.5) / speed * 0.95, "{elapsed} s");
    assert!(
        states as f64 >= 0.5 * 50.0 * (12.0 - 5.5) / speed,
        "{states} states in {elapsed} s"
    );

    // The try saved, and replayed by `handover run` to the same outcome and release.
    send(&mut ws, json!({"type": "save"})).await;
    let (saved, _) = until(&mut ws, "recording").await;
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join(saved["file"].as_str().unwrap()),
        saved["csv"].as_str().unwrap(),
    )
    .unwrap();
    let scenario = dir.path().join(saved["scenario_file"].as_str().unwrap());
    std::fs::write(&scenario, saved["scenario"].as_str().unwrap()).unwrap();
    let out = dir.path().join("out");
    let run = Command::new(env!("CARGO_BIN_EXE_handover"))
        .arg("run")
        .arg(&scenario)
        .args(["--no-plots", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["outcome"], "handed_over");
    let replayed = summary["giver_release_time"].as_f64().unwrap();
    assert!(
        (replayed - release).abs() < 1e-6,
        "live {release}, replayed {replayed}"
    );

    // Ctrl-C: the open try is closed (going away), the server says so and exits 0, even with
    // a client that has sent half a request and never sends the rest.
    let mut half_sent = TcpStream::connect(&address).unwrap();
    write!(half_sent, "GET / HTTP/1.1\r\nHost: 127.0").unwrap();
    std::thread::sleep(Duration::from_millis(100));
    let stopped = Command::new("kill")
        .args(["-INT", &server.child.id().to_string()])
        .status()
        .unwrap();
    assert!(stopped.success());
    let (closed, _) = until(&mut ws, "closed").await;
    assert!(
        closed["frame"].as_str().unwrap().contains("Away"),
        "{closed}"
    );
    let deadline = Instant::now() + Duration::from_secs(20);
    let status = loop {
        if let Some(s) = server.child.try_wait().unwrap() {
            break s;
        }
        assert!(Instant::now() < deadline, "the server did not stop");
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(status.success(), "{status:?}");
    let mut rest = String::new();
    server.stdout.read_to_string(&mut rest).unwrap();
    assert!(rest.contains("handover live: stopped"), "{rest}");
    drop(half_sent);
}

#[test]
fn a_port_in_use_is_refused_with_exit_2() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port();
    let out = Command::new(env!("CARGO_BIN_EXE_handover"))
        .args(["live", "--port", &port.to_string()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!("--port {port}: cannot listen on 127.0.0.1:{port}")),
        "{err}"
    );
    let out = Command::new(env!("CARGO_BIN_EXE_handover"))
        .args(["live", "--preset", "one-hand"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("a preset with a receiver"));
}
