//! Protocol tests of `clothtool serve` without a browser (issue 14): bad messages are
//! answered and dropped, floods are rate limited, one client controls, a non-local bind
//! needs its token, a dropped connection leaves a complete, valid take marked incomplete,
//! a take's trace re-simulates (`clothtool simulate --trace`) to the same frames, and with
//! a model (`serve --model`) the verdict after a release carries the model's label.

#[path = "common/serve_client.rs"]
mod serve_client;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use serve_client::{Received, connect, input, input_of, start_server, start_server_with_model};

const T: Duration = Duration::from_secs(5);

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("clothtool-serve-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime")
}

/// Waits for a file to appear (the writer thread commits takes).
fn wait_for(path: &Path) {
    let t0 = Instant::now();
    while !path.exists() {
        assert!(t0.elapsed() < T, "{} was not written", path.display());
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn tag<'a>(h: &'a dataset::Header, key: &str) -> Option<&'a str> {
    h.task
        .tags
        .iter()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.as_str())
}

#[test]
fn bad_messages_are_answered_and_dropped() {
    let dir = temp_dir("bad");
    let server = start_server(&dir, "127.0.0.1");
    let addr = server.addr();
    runtime().block_on(async {
        let mut c = connect(addr, "").await.expect("connects");
        let hello = c.expect_type("hello", T).await;
        assert_eq!(hello["role"], "control");
        assert_eq!(hello["particles"], 400);
        let good = input(1, [[0.0, 0.0, 0.3], [0.1, 0.0, 0.3]], [0.0, 0.0]).to_string();
        let cases: Vec<(String, &str)> = vec![
            (
                format!("{{\"type\":\"reset\",\"pad\":\"{}\"}}", "x".repeat(6000)),
                "too_large",
            ),
            (good.replace("0.3", "NaN"), "json"),
            (good.replace("0.3", "1e999"), "json"),
            (r#"{"type":"teleport"}"#.to_owned(), "json"),
            (good.replace("[0,0,0,1]", "[0,0,0,3]"), "invalid"),
            (
                good.replace("\"trigger\":0.0", "\"trigger\":-1.0"),
                "invalid",
            ),
            (
                r#"{"type":"input","seq":2,"hands":[{"pos":[0,0,0],"rot":[0,0,0,1],"trigger":0}]}"#
                    .to_owned(),
                "json",
            ),
            ("{".to_owned(), "json"),
        ];
        for (text, code) in &cases {
            // Errors are answered at most every 200 ms per client.
            tokio::time::sleep(Duration::from_millis(210)).await;
            c.send_text(text.clone()).await;
            let e = c.expect_type("error", T).await;
            assert_eq!(e["code"], *code, "{text:.80}: {e}");
        }
        tokio::time::sleep(Duration::from_millis(210)).await;
        c.send_binary(vec![1, 2, 3]).await;
        assert_eq!(c.expect_type("error", T).await["code"], "binary");
        // Still served: a good input is applied and echoed in the state frames.
        c.send_json(input(77, [[0.05, 0.0, 0.3], [0.1, 0.0, 0.3]], [0.0, 0.0]))
            .await;
        let s = c.state_reflecting(77, T).await;
        assert!(
            (s.controllers[0][0] - 0.05).abs() < 1e-6,
            "{:?}",
            s.controllers
        );
        c.close().await;
    });
    server.shutdown();
}

#[test]
fn a_flood_is_rate_limited_and_the_session_survives() {
    let dir = temp_dir("flood");
    let server = start_server(&dir, "127.0.0.1");
    let addr = server.addr();
    runtime().block_on(async {
        let mut c = connect(addr, "").await.expect("connects");
        c.expect_type("hello", T).await;
        for seq in 1..=3000u32 {
            c.send_json(input(seq, [[0.0, 0.0, 0.3], [0.1, 0.0, 0.3]], [0.0, 0.0]))
                .await;
        }
        let e = c.expect_type("error", T).await;
        assert_eq!(e["code"], "rate_limited", "{e}");
        // The bucket refills; the same connection is served again.
        tokio::time::sleep(Duration::from_millis(1500)).await;
        c.send_json(serde_json::json!({"type": "ping", "id": 9}))
            .await;
        assert_eq!(c.expect_type("pong", T).await["id"], 9);
        c.send_json(input(5000, [[0.02, 0.0, 0.3], [0.1, 0.0, 0.3]], [0.0, 0.0]))
            .await;
        c.state_reflecting(5000, T).await;
    });
    let times = server.shutdown();
    assert!(times.steps > 0);
}

#[test]
fn one_client_controls_and_others_watch() {
    let dir = temp_dir("control");
    let server = start_server(&dir, "127.0.0.1");
    let addr = server.addr();
    runtime().block_on(async {
        let mut a = connect(addr, "").await.expect("connects");
        assert_eq!(a.expect_type("hello", T).await["role"], "control");
        let mut b = connect(addr, "").await.expect("connects");
        assert_eq!(b.expect_type("hello", T).await["role"], "watch");
        b.send_json(input(1, [[0.0, 0.0, 0.3], [0.1, 0.0, 0.3]], [1.0, 0.0]))
            .await;
        assert_eq!(b.expect_type("error", T).await["code"], "not_controlling");
        tokio::time::sleep(Duration::from_millis(210)).await;
        b.send_json(serde_json::json!({"type": "record", "on": true}))
            .await;
        assert_eq!(b.expect_type("error", T).await["code"], "not_controlling");
        tokio::time::sleep(Duration::from_millis(210)).await;
        b.send_json(serde_json::json!({"type": "control"})).await;
        assert_eq!(b.expect_type("error", T).await["code"], "busy");
        // The watcher sees the controller's input.
        a.send_json(input(3, [[0.07, 0.0, 0.3], [0.1, 0.0, 0.3]], [0.0, 0.0]))
            .await;
        let s = b.state_reflecting(3, T).await;
        assert!((s.controllers[0][0] - 0.07).abs() < 1e-6);
        assert_eq!(s.flags & serve::protocol::flags::CONTROLLING, 0);
        // When the controller leaves, the watcher may take over.
        a.close().await;
        // The server notices the close on its own schedule: ask until it grants control.
        let t0 = Instant::now();
        loop {
            tokio::time::sleep(Duration::from_millis(210)).await;
            b.send_json(serde_json::json!({"type": "control"})).await;
            let deadline = Instant::now() + Duration::from_millis(500);
            let mut granted = false;
            while let Some(m) = b
                .recv(deadline.saturating_duration_since(Instant::now()))
                .await
            {
                if let Received::Text(v) = m
                    && v["type"] == "role"
                {
                    assert_eq!(v["role"], "control");
                    granted = true;
                    break;
                }
            }
            if granted {
                break;
            }
            assert!(t0.elapsed() < T, "control was not handed over");
        }
        b.send_json(input(4, [[0.08, 0.0, 0.3], [0.1, 0.0, 0.3]], [0.0, 0.0]))
            .await;
        let s = b.state_reflecting(4, T).await;
        assert_ne!(s.flags & serve::protocol::flags::CONTROLLING, 0);
    });
    server.shutdown();
}

#[test]
fn a_non_local_bind_needs_the_token() {
    let dir = temp_dir("token");
    let server = start_server(&dir, "0.0.0.0");
    let addr = server.addr();
    let token = server
        .token()
        .expect("a non-local bind has a token")
        .to_owned();
    assert_eq!(token.len(), 32);
    assert!(server.url("host").contains(&format!("?token={token}")));
    runtime().block_on(async {
        let refused =
            |r: Result<serve_client::Client, tokio_tungstenite::tungstenite::Error>| match r {
                Err(tokio_tungstenite::tungstenite::Error::Http(resp)) => resp.status().as_u16(),
                Err(e) => panic!("expected an HTTP refusal, got {e}"),
                Ok(_) => panic!("connected without the right token"),
            };
        assert_eq!(refused(connect(addr, "").await), 403);
        assert_eq!(refused(connect(addr, "token=0123").await), 403);
        let wrong = format!("token={}", "f".repeat(32));
        assert_eq!(refused(connect(addr, &wrong).await), 403);
        let mut c = connect(addr, &format!("token={token}"))
            .await
            .expect("the token opens the WebSocket");
        assert_eq!(c.expect_type("hello", T).await["role"], "control");
    });
    server.shutdown();
}

#[test]
fn a_dropped_connection_leaves_a_valid_take_marked_incomplete() {
    let dir = temp_dir("drop");
    let server = start_server(&dir, "127.0.0.1");
    let addr = server.addr();
    runtime().block_on(async {
        let mut c = connect(addr, "").await.expect("connects");
        c.expect_type("hello", T).await;
        c.send_json(serde_json::json!({"type": "sequence", "number": 1}))
            .await;
        c.send_json(serde_json::json!({"type": "record", "on": true}))
            .await;
        let st = loop {
            let s = c.expect_type("status", T).await;
            if s["recording"] == true {
                break s;
            }
        };
        assert_eq!(st["file"], "01_1PC_1PC_1PC_1PC_00");
        for seq in 1..=60u32 {
            let x = -0.1 + 0.002 * seq as f32;
            c.send_json(input(seq, [[x, -0.1, 0.2], [0.1, 0.0, 0.3]], [0.0, 0.0]))
                .await;
            tokio::time::sleep(Duration::from_millis(16)).await;
        }
        // No stop: the tab closes.
        drop(c);
    });
    let rec = dir.join("01_1PC_1PC_1PC_1PC_00.xml");
    wait_for(&rec);
    wait_for(&dir.join("01_1PC_1PC_1PC_1PC_00.jsonl"));
    let r = dataset::read(&rec, &dataset::ReadOptions::default()).expect("a valid recording");
    assert_eq!(tag(&r.header, "status"), Some("incomplete"));
    assert_eq!(r.header.task.sequence, "1PC_1PC_1PC_1PC");
    assert!(r.frames.len() >= 5, "{} frames", r.frames.len());
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_clothtool"))
        .arg("validate")
        .arg(&rec)
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    server.shutdown();
}

/// A corner fold sent as a page would (the scripted `corner-fold` trace played in real
/// time), then `simulate --trace` on the saved trace: the same frames.
#[test]
fn a_take_re_simulates_to_the_same_recording() {
    let dir = temp_dir("resim");
    let server = start_server(&dir, "127.0.0.1");
    let addr = server.addr();
    let scene = clothtool::episode::load_scene("napkin")
        .expect("scene")
        .scene;
    let script = clothtool::episode::corner_fold_trace(&scene);
    runtime().block_on(async {
        let mut c = connect(addr, "").await.expect("connects");
        c.expect_type("hello", T).await;
        c.send_json(serde_json::json!({"type": "sequence", "number": 1}))
            .await;
        c.send_json(serde_json::json!({"type": "record", "on": true}))
            .await;
        loop {
            if c.expect_type("status", T).await["recording"] == true {
                break;
            }
        }
        let t0 = Instant::now();
        let mut seq = 0;
        while t0.elapsed().as_secs_f64() < script.duration_s() {
            seq += 1;
            c.send_json(input_of(seq, &script.at(t0.elapsed().as_secs_f64())))
                .await;
            // Drain what arrived, so the socket never backs up.
            while let Some(m) = c.recv(Duration::from_millis(1)).await {
                if let Received::Text(v) = m {
                    assert_ne!(v["type"], "error", "{v}");
                }
            }
            tokio::time::sleep(Duration::from_millis(8)).await;
        }
        c.send_json(serde_json::json!({"type": "record", "on": false}))
            .await;
        let saved = c.expect_type("saved", T).await;
        assert_eq!(saved["complete"], true, "{saved}");
    });
    server.shutdown();
    let rec = dir.join("01_1PC_1PC_1PC_1PC_00.xml");
    let trace = dir.join("01_1PC_1PC_1PC_1PC_00.jsonl");
    let again = dir.join("again.xml");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_clothtool"))
        .args(["simulate", "--quiet", "--scene", "napkin", "--trace"])
        .arg(&trace)
        .arg("--out")
        .arg(&again)
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let live = dataset::read(&rec, &dataset::ReadOptions::default()).expect("the take reads");
    let sim = dataset::read(&again, &dataset::ReadOptions::default()).expect("re-simulated");
    assert_eq!(tag(&live.header, "status"), Some("complete"));
    assert!(live.frames.len() > 40, "{} frames", live.frames.len());
    assert_eq!(live.frames.len(), sim.frames.len());
    for (a, b) in live.frames.iter().zip(&sim.frames) {
        assert_eq!(a, b, "frame {}", a.index);
    }
    // It was a fold: c0 was held, and the state check after it says FO_1C.
    assert!(
        live.frames
            .iter()
            .any(|f| f.grasp_points[0].holder != dataset::Holder::None)
    );
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_clothtool"))
        .arg("check")
        .arg(&rec)
        .output()
        .expect("runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("FO_1C"), "{text}");
}

/// With a model, the verdict after a manipulation carries the label the model predicts
/// for the cloth then; without one it has no `model` field (the other tests' servers).
#[test]
fn a_served_session_with_a_model_reports_a_label_after_a_release() {
    let dir = temp_dir("model");
    // Labels from the registry's data file, never from code: a stump on the first dGLI
    // coordinate with a threshold no cloth reaches (every sample goes left), so the label
    // is known whatever the fold did, and a one-leaf tree that pulls the mean.
    let registry = dataset::Registry::builtin().expect("shipped registry");
    let names: Vec<String> = registry
        .labels
        .labels
        .iter()
        .take(2)
        .map(|l| l.name.clone())
        .collect();
    let model = serde_json::json!({
        "format": "clothtool.forest", "version": 1, "repr": "dgli", "n_features": 28,
        "classes": names,
        "trees": [
            {"nodes": [
                {"feature": 0, "threshold": 1e300, "left": 1, "right": 2, "value": [1, 1]},
                {"value": [0, 5]}, {"value": [5, 0]}]},
            {"nodes": [{"value": [1, 3]}]}]
    });
    let path = dir.join("model.json");
    std::fs::write(&path, model.to_string()).expect("model written");
    let forest = clothtool::forest::Forest::load(&path).expect("a valid model");
    let server = start_server_with_model(&dir, "127.0.0.1", Some(forest));
    let addr = server.addr();
    let scene = clothtool::episode::load_scene("napkin")
        .expect("scene")
        .scene;
    let script = clothtool::episode::corner_fold_trace(&scene);
    let verdict = runtime().block_on(async {
        let mut c = connect(addr, "").await.expect("connects");
        c.expect_type("hello", T).await;
        c.send_json(serde_json::json!({"type": "sequence", "number": 1}))
            .await;
        let t0 = Instant::now();
        let mut seq = 0;
        let mut verdict = None;
        // The script, then up to 3 s for the cloth to settle and the verdict to come.
        while verdict.is_none() && t0.elapsed().as_secs_f64() < script.duration_s() + 3.0 {
            seq += 1;
            let t = t0.elapsed().as_secs_f64().min(script.duration_s());
            c.send_json(input_of(seq, &script.at(t))).await;
            while let Some(m) = c.recv(Duration::from_millis(1)).await {
                if let Received::Text(v) = m {
                    assert_ne!(v["type"], "error", "{v}");
                    if v["type"] == "verdict" {
                        verdict = Some(v);
                    }
                }
            }
            tokio::time::sleep(Duration::from_millis(8)).await;
        }
        verdict
    });
    server.shutdown();
    let v = verdict.expect("a verdict after the release");
    assert_eq!(v["model"]["label"], names[1], "{v}");
    assert_eq!(v["model"]["repr"], "dgli", "{v}");
    // Tree 1 says [0, 1], tree 2 [0.25, 0.75]: the mean is 0.875.
    let p = v["model"]["probability"].as_f64().expect("a number");
    assert!((p - 0.875).abs() < 1e-12, "{v}");
    assert!(v["checks"].is_array() || v["checks"].is_object(), "{v}");
}
