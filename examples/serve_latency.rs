//! Latency of `clothtool serve` on loopback: input message to the first state frame that
//! reflects it (the frame's `input_seq` echoes the input's `seq`), p50 and p99 over a
//! run, with a page-like client sending at 60 Hz; and the solver's time per step.
//!
//! ```sh
//! cargo run --release --example serve_latency -- 10
//! ```
//! (the argument is the run length in seconds, default 10; docs/PERFORMANCE.md).

#[path = "../tests/common/serve_client.rs"]
mod serve_client;

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use serve_client::{Received, connect, input, start_server};

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let k = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[k.min(sorted.len() - 1)]
}

fn main() {
    let secs: f64 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(10.0);
    let dir = std::env::temp_dir().join(format!("clothtool-serve-latency-{}", std::process::id()));
    let server = start_server(&dir, "127.0.0.1");
    let addr = server.addr();
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime");
    let latencies = rt.block_on(async move {
        let mut c = connect(addr, "").await.expect("connects");
        c.expect_type("hello", Duration::from_secs(5)).await;
        let mut pending: VecDeque<(u32, Instant)> = VecDeque::new();
        let mut out = Vec::new();
        let t0 = Instant::now();
        let mut next_send = Instant::now();
        let mut seq = 0u32;
        while t0.elapsed().as_secs_f64() < secs {
            if Instant::now() >= next_send {
                seq += 1;
                let x = 0.2 * (seq as f32 * 0.05).sin();
                c.send_json(input(seq, [[x, -0.4, 0.3], [0.3, -0.4, 0.3]], [0.0, 0.0]))
                    .await;
                pending.push_back((seq, Instant::now()));
                next_send += Duration::from_micros(16_667);
            }
            let wait = next_send.saturating_duration_since(Instant::now());
            if let Some(Received::State(s)) = c.recv(wait.max(Duration::from_micros(100))).await {
                let now = Instant::now();
                while pending.front().is_some_and(|(q, _)| *q <= s.input_seq) {
                    let (_, sent) = pending.pop_front().expect("non-empty");
                    out.push(now.duration_since(sent).as_secs_f64() * 1e3);
                }
            }
        }
        c.close().await;
        out
    });
    let times = server.shutdown();
    let _ = std::fs::remove_dir_all(&dir);
    let mut sorted = latencies.clone();
    sorted.sort_by(f64::total_cmp);
    assert!(!sorted.is_empty(), "no input was reflected");
    println!(
        "input -> first state frame reflecting it, loopback, 60 Hz input for {secs} s: {} samples",
        sorted.len()
    );
    println!(
        "  p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms",
        percentile(&sorted, 0.5),
        percentile(&sorted, 0.99),
        sorted[sorted.len() - 1]
    );
    println!(
        "solver step (napkin 20 x 20): mean {:.3} ms, max {:.3} ms over {} steps; {} steps started late",
        1e3 * times.total_s / times.steps.max(1) as f64,
        1e3 * times.max_s,
        times.steps,
        times.late
    );
}
