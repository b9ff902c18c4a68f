//! Bank overhead per call on loopback: one 224x224x3 u8 image and a 6-value f32
//! state in, a [50, 6] f32 chunk out, scripted (no-op) backend; p50 and p99.
//!
//! In one run it measures
//! * the Rust client against the Rust bank (in this process);
//! * openpi-client's Python `WebsocketClientPolicy` against a minimal Python server of
//!   the same protocol (websockets + msgpack-numpy, no-op policy), both in
//!   subprocesses (benches/py_overhead.py);
//! * the same Python client against the Rust bank (isolates the server side);
//! * the transport floor: the same bytes over blocking loopback TCP;
//! * the bank's own work in process (decode, dispatch, encode), no network.
//!
//! Round trips are timed by the clients; "in the server" is the servers' own
//! `prev_total_ms` (request received to reply sent).
//!
//!     cargo bench -p grasp-bank --bench overhead        (GRASP_BENCH_N=2000 by default)
//!
//! Python: `GRASP_PYTHON`, else the workspace's .venv (scripts/setup-python).

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use grasp_bank::{Bank, Limits, ScriptedBackend, ScriptedConfig, SkillSpec};
use grasp_openpi::{Client, ClientConfig, DType, NdArray, Server, ServerConfig, Value};

fn percentiles(mut t: Vec<f64>) -> (f64, f64, f64) {
    t.sort_by(f64::total_cmp);
    let at = |q: f64| {
        // numpy's default (linear) percentile.
        let pos = q * (t.len() - 1) as f64;
        let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
        t[lo] + (t[hi] - t[lo]) * (pos - lo as f64)
    };
    let mean = t.iter().sum::<f64>() / t.len() as f64;
    (at(0.5), at(0.99), mean)
}

/// The transport floor: the same bytes (one encoded request out, one encoded reply
/// back) over blocking loopback TCP between two threads, no websocket, no codec.
fn raw_tcp(n: usize, warmup: usize, request: usize, reply: usize) -> (f64, f64, f64) {
    use std::io::{Read, Write};
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = l.local_addr().unwrap();
    let server = std::thread::spawn(move || {
        let (mut s, _) = l.accept().unwrap();
        s.set_nodelay(true).unwrap();
        let (mut buf, out) = (vec![0u8; request], vec![1u8; reply]);
        while s.read_exact(&mut buf).is_ok() {
            s.write_all(&out).unwrap();
        }
    });
    let mut c = std::net::TcpStream::connect(addr).unwrap();
    c.set_nodelay(true).unwrap();
    let (msg, mut back) = (vec![2u8; request], vec![0u8; reply]);
    let mut t = Vec::with_capacity(n);
    for i in 0..n + warmup {
        let t0 = Instant::now();
        c.write_all(&msg).unwrap();
        c.read_exact(&mut back).unwrap();
        if i >= warmup {
            t.push(t0.elapsed().as_secs_f64() * 1000.0);
        }
    }
    drop(c);
    server.join().unwrap();
    percentiles(t)
}

fn observation() -> Value {
    let img: Vec<u8> = (0..224 * 224 * 3).map(|i| (i * 7 % 256) as u8).collect();
    Value::map([
        (
            "observation/image",
            NdArray::new(DType::U8, vec![224, 224, 3], img)
                .unwrap()
                .into(),
        ),
        (
            "observation/state",
            NdArray::from_slice(vec![6], &[0f32; 6]).unwrap().into(),
        ),
        ("skill", "bench".into()),
    ])
}

fn main() {
    let n: usize = std::env::var("GRASP_BENCH_N")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2000);
    let warmup = (n / 10).max(50);
    let python = std::env::var_os("GRASP_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../.venv/bin/python")
        });
    assert!(
        python.exists(),
        "python not found at {} (set GRASP_PYTHON or run scripts/setup-python)",
        python.display()
    );

    // The bank runs on its own runtime (as in `grasp bank serve`), the client on a
    // single-threaded one in this thread (as in the orchestrator's process).
    let server_rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .unwrap();
    let handle = server_rt.block_on(async {
        let mut spec = SkillSpec::new("bench", "Run the benchmark");
        spec.limits = Limits {
            max_steps: u32::MAX,
            max_seconds: grasp_bank::bounds::MAX_SECONDS,
        };
        let backend = Arc::new(ScriptedBackend::new(ScriptedConfig::default()));
        let bank = Bank::builder().skill(spec, backend).build().await.unwrap();
        let config = ServerConfig {
            addr: "127.0.0.1:0".parse().unwrap(),
            ..ServerConfig::default()
        };
        Server::bind(Arc::new(bank), config).await.unwrap().spawn()
    });
    let client_rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let rust = client_rt.block_on(async {
        let mut client = Client::connect(
            &format!("ws://{}", handle.local_addr()),
            ClientConfig::default(),
        )
        .await
        .unwrap();
        let obs = observation();
        for _ in 0..warmup {
            client.infer(&obs).await.unwrap();
        }
        let mut t = Vec::with_capacity(n);
        let mut server = Vec::with_capacity(n);
        for _ in 0..n {
            let t0 = Instant::now();
            let r = client.infer(&obs).await.unwrap();
            t.push(t0.elapsed().as_secs_f64() * 1000.0);
            assert_eq!(r.actions.shape(), &[50, 6]);
            server.push(r.server_timing("prev_total_ms").unwrap());
        }
        (percentiles(t), percentiles(server))
    });

    let request_len = grasp_openpi::encode(&observation()).unwrap().len();
    let floor = raw_tcp(n, warmup, request_len, 1300);

    // The bank's own work without any network: decode, dispatch, backend, encode.
    let in_process = client_rt.block_on(async {
        let mut spec = SkillSpec::new("bench", "Run the benchmark");
        spec.limits = Limits {
            max_steps: u32::MAX,
            max_seconds: grasp_bank::bounds::MAX_SECONDS,
        };
        let backend = Arc::new(ScriptedBackend::new(ScriptedConfig::default()));
        let bank = Arc::new(Bank::builder().skill(spec, backend).build().await.unwrap());
        let mut conn = bank.connection();
        let request = grasp_openpi::Bytes::from(grasp_openpi::encode(&observation()).unwrap());
        let mut t = Vec::with_capacity(n);
        for i in 0..n + warmup {
            let t0 = Instant::now();
            let reply = conn.call_bytes(&request).await.unwrap();
            if i >= warmup {
                t.push(t0.elapsed().as_secs_f64() * 1000.0);
            }
            assert!(reply.len() > 1200);
        }
        percentiles(t)
    });

    let port = handle.local_addr().port();
    let out = std::process::Command::new(&python)
        .arg(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("benches/py_overhead.py"))
        .args([
            "--n",
            &n.to_string(),
            "--warmup",
            &warmup.to_string(),
            "--bank-port",
            &port.to_string(),
        ])
        .output()
        .expect("run benches/py_overhead.py");
    assert!(
        out.status.success(),
        "py_overhead.py failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let line = String::from_utf8_lossy(&out.stdout);
    let v: serde_json::Value = serde_json::from_str(line.trim()).expect("json from py_overhead.py");
    server_rt.block_on(handle.shutdown()).unwrap();

    let (rust, rust_server) = rust;
    let row = |name: &str, (p50, p99, mean): (f64, f64, f64)| {
        println!("  {name:<44} p50 {p50:>7.3} ms   p99 {p99:>7.3} ms   mean {mean:>7.3} ms");
    };
    let py = |k: &str, pre: &str| {
        let f = |q: &str| v[k][format!("{pre}{q}")].as_f64().unwrap();
        (f("p50_ms"), f("p99_ms"), f("mean_ms"))
    };
    println!("bank overhead per call, {n} calls (224x224x3 u8 + 6 f32 in, 50x6 f32 out, no-op policy, loopback)");
    println!("round trip, client side:");
    row("rust client   -> rust bank (scripted)", rust);
    row(
        "python client -> python openpi-style server",
        py("python_server", ""),
    );
    row("python client -> rust bank", py("rust_bank", ""));
    println!("in the server, request received to reply sent (prev_total_ms):");
    row("rust bank (rust client)", rust_server);
    row("python openpi-style server", py("python_server", "server_"));
    row("rust bank (python client)", py("rust_bank", "server_"));
    println!("transport floor, same bytes over blocking loopback TCP (no websocket, no codec):");
    row("raw tcp", floor);
    println!("in process, no network (Connection::call_bytes: decode, dispatch, encode):");
    row("rust bank", in_process);
    println!(
        "p50 ratios, python / rust: round trip {:.1}x (whole stacks), {:.1}x (same python client); \
         above the transport floor {:.1}x; in the server {:.1}x",
        py("python_server", "").0 / rust.0,
        py("python_server", "").0 / py("rust_bank", "").0,
        (py("python_server", "").0 - floor.0) / (rust.0 - floor.0),
        py("python_server", "server_").0 / rust_server.0,
    );
}
