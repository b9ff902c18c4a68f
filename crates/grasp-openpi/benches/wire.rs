//! The wire's own cost per call, on the messages of the bank's overhead bench (one
//! 224x224x3 u8 image and a 6-value f32 state in, a [50, 6] f32 chunk out): the
//! codec in process (zero-copy decode of the request, encode of the reply), and the
//! round trip of the Rust client against this server with a no-op policy on
//! loopback; p50, p99 and mean.
//!
//!     cargo bench -p grasp-openpi --bench wire        (GRASP_BENCH_N=2000 by default)
//!
//! `cargo bench -p grasp-bank --bench overhead` adds the bank's own work and openpi's
//! Python client and server.

use std::sync::Arc;
use std::time::Instant;

use grasp_openpi::{
    decode_bytes, encode, Bytes, Client, ClientConfig, DType, NdArray, Policy, PolicySession,
    Server, ServerConfig, Value,
};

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
    ])
}

fn reply() -> Value {
    Value::map([("actions", NdArray::filled_f32(50, 6, 0.0).into())])
}

/// Answers every request with the same [50, 6] chunk.
struct NoOp(Value);

impl Policy for NoOp {
    type Session = NoOpSession;
    fn metadata(&self) -> &Value {
        &self.0
    }
    fn connect(self: &Arc<Self>) -> NoOpSession {
        NoOpSession
    }
}

struct NoOpSession;

impl PolicySession for NoOpSession {
    type Error = std::convert::Infallible;
    async fn call(&mut self, _request: Value) -> Result<Value, Self::Error> {
        Ok(reply())
    }
}

/// Microseconds per call of `f`, measured `n` times after `warmup`.
fn time_us(n: usize, warmup: usize, mut f: impl FnMut()) -> (f64, f64, f64) {
    let mut t = Vec::with_capacity(n);
    for i in 0..n + warmup {
        let t0 = Instant::now();
        f();
        if i >= warmup {
            t.push(t0.elapsed().as_secs_f64() * 1e6);
        }
    }
    percentiles(t)
}

fn main() {
    let n: usize = std::env::var("GRASP_BENCH_N")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2000);
    let warmup = (n / 10).max(50);

    let request = Bytes::from(encode(&observation()).unwrap());
    let decode = time_us(n, warmup, || {
        std::hint::black_box(decode_bytes(std::hint::black_box(&request)).unwrap());
    });
    let out = reply();
    let encode_reply = time_us(n, warmup, || {
        std::hint::black_box(encode(std::hint::black_box(&out)).unwrap());
    });

    // The server on its own runtime, the client on a single-threaded one in this
    // thread, as in the bank's bench.
    let server_rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .unwrap();
    let handle = server_rt.block_on(async {
        let policy = Arc::new(NoOp(Value::map([("server", Value::from("no-op"))])));
        let config = ServerConfig {
            addr: "127.0.0.1:0".parse().unwrap(),
            ..ServerConfig::default()
        };
        Server::bind(policy, config).await.unwrap().spawn()
    });
    let client_rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let round_trip = client_rt.block_on(async {
        let mut client = Client::connect(
            &format!("ws://{}", handle.local_addr()),
            ClientConfig::default(),
        )
        .await
        .unwrap();
        let obs = observation();
        let mut t = Vec::with_capacity(n);
        for i in 0..n + warmup {
            let t0 = Instant::now();
            let r = client.infer(&obs).await.unwrap();
            if i >= warmup {
                t.push(t0.elapsed().as_secs_f64() * 1000.0);
            }
            assert_eq!(r.actions.shape(), &[50, 6]);
        }
        percentiles(t)
    });
    server_rt.block_on(handle.shutdown()).unwrap();

    let row = |name: &str, unit: &str, (p50, p99, mean): (f64, f64, f64)| {
        println!(
            "  {name:<44} p50 {p50:>8.3} {unit}   p99 {p99:>8.3} {unit}   mean {mean:>8.3} {unit}"
        );
    };
    println!(
        "openpi wire per call, {n} calls ({} B request: 224x224x3 u8 + 6 f32; [50, 6] f32 reply)",
        request.len()
    );
    println!("codec, in process:");
    row("decode the request (zero-copy)", "us", decode);
    row("encode the reply", "us", encode_reply);
    println!("round trip on loopback, client side:");
    let name = "rust client -> grasp-openpi server (no-op)";
    row(name, "ms", round_trip);
}
