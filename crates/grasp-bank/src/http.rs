//! The HTTP side of the bank's port: the websocket upgrade, `GET /healthz`, and the
//! API key check, before any websocket frame.
//!
//! openpi serves `GET /healthz` on the policy port through websockets'
//! `process_request` hook, answering `200 OK` to it and passing every other request
//! to the websocket handshake. The bank reads the request head itself (bounded in
//! size; the caller bounds it in time) and does the same: `/healthz` gets
//! `200 OK` (no key needed, so that probes work), a request without the websocket
//! upgrade headers gets `426`, a missing or wrong key `401`, and an upgrade gets `101`
//! with `Sec-WebSocket-Accept` (RFC 6455 4.2.2). No extension is negotiated, so
//! permessage-deflate offers are declined, matching openpi's `compression=None`.
//!
//! The API key may come as `Authorization: Bearer <key>`, `Authorization: Api-Key
//! <key>` (what openpi's `WebsocketClientPolicy(api_key=...)` sends) or
//! `x-api-key: <key>`.

use subtle::ConstantTimeEq;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio_tungstenite::tungstenite::handshake::derive_accept_key;

/// Largest request head accepted.
const MAX_HEAD: usize = 16 * 1024;

/// What the request head asked for.
#[derive(Debug)]
pub(crate) enum Outcome {
    /// Answered `/healthz`; close.
    Health,
    /// Refused with this HTTP status; close.
    Rejected(u16, String),
    /// Upgraded; these bytes came after the head and belong to the websocket.
    Upgrade(Vec<u8>),
}

/// Reads the request head from `stream`, answers it, and tells what happened.
pub(crate) async fn handshake<S>(stream: &mut S, api_key: Option<&str>) -> std::io::Result<Outcome>
where
    S: tokio::io::AsyncRead + tokio::io::AsyncWrite + Unpin,
{
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 2048];
    let (head_len, decision) = loop {
        let n = stream.read(&mut chunk).await?;
        if n == 0 {
            return Ok(Outcome::Rejected(
                0,
                "connection closed during the request head".into(),
            ));
        }
        buf.extend_from_slice(&chunk[..n]);
        let mut headers = [httparse::EMPTY_HEADER; 48];
        let mut req = httparse::Request::new(&mut headers);
        match req.parse(&buf) {
            Ok(httparse::Status::Complete(len)) => break (len, decide(&req, api_key)),
            Ok(httparse::Status::Partial) if buf.len() < MAX_HEAD => continue,
            Ok(httparse::Status::Partial) => {
                break (
                    buf.len(),
                    Decision::Refuse(431, "request head too large".into()),
                )
            }
            Err(e) => {
                break (
                    buf.len(),
                    Decision::Refuse(400, format!("bad HTTP request: {e}")),
                )
            }
        }
    };
    match decision {
        Decision::Health(head_only) => {
            let body = if head_only { "" } else { "OK\n" };
            let resp = format!(
                "HTTP/1.1 200 OK\r\nContent-Type: text/plain\r\nContent-Length: 3\r\nConnection: close\r\n\r\n{body}"
            );
            stream.write_all(resp.as_bytes()).await?;
            stream.flush().await?;
            Ok(Outcome::Health)
        }
        Decision::Refuse(status, why) => {
            let (reason, extra) = match status {
                400 => ("Bad Request", ""),
                401 => ("Unauthorized", "WWW-Authenticate: Bearer\r\n"),
                405 => ("Method Not Allowed", "Allow: GET\r\n"),
                426 => (
                    "Upgrade Required",
                    "Upgrade: websocket\r\nSec-WebSocket-Version: 13\r\n",
                ),
                431 => ("Request Header Fields Too Large", ""),
                _ => ("Service Unavailable", ""),
            };
            let body = format!("{why}\n");
            let resp = format!(
                "HTTP/1.1 {status} {reason}\r\n{extra}Content-Type: text/plain\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
                body.len()
            );
            stream.write_all(resp.as_bytes()).await?;
            stream.flush().await?;
            Ok(Outcome::Rejected(status, why))
        }
        Decision::Accept(key) => {
            let resp = format!(
                "HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Accept: {}\r\n\r\n",
                derive_accept_key(key.as_bytes())
            );
            stream.write_all(resp.as_bytes()).await?;
            stream.flush().await?;
            Ok(Outcome::Upgrade(buf.split_off(head_len)))
        }
    }
}

/// Writes a `503` for a connection refused before reading its request.
pub(crate) async fn busy<S>(stream: &mut S) -> std::io::Result<()>
where
    S: tokio::io::AsyncWrite + Unpin,
{
    let body = "too many connections\n";
    let resp = format!(
        "HTTP/1.1 503 Service Unavailable\r\nContent-Type: text/plain\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    );
    stream.write_all(resp.as_bytes()).await?;
    stream.flush().await
}

enum Decision {
    /// `true` for HEAD (no body).
    Health(bool),
    Refuse(u16, String),
    Accept(String),
}

fn header<'a>(req: &'a httparse::Request<'_, '_>, name: &str) -> Option<&'a str> {
    req.headers
        .iter()
        .find(|h| h.name.eq_ignore_ascii_case(name))
        .and_then(|h| std::str::from_utf8(h.value).ok())
        .map(str::trim)
}

fn has_token(value: Option<&str>, token: &str) -> bool {
    value.is_some_and(|v| v.split(',').any(|t| t.trim().eq_ignore_ascii_case(token)))
}

fn decide(req: &httparse::Request<'_, '_>, api_key: Option<&str>) -> Decision {
    let method = req.method.unwrap_or("");
    let path = req.path.unwrap_or("/").split('?').next().unwrap_or("/");
    if path == "/healthz" && (method == "GET" || method == "HEAD") {
        return Decision::Health(method == "HEAD");
    }
    if method != "GET" {
        return Decision::Refuse(405, format!("method {method} not allowed"));
    }
    let upgrade = has_token(header(req, "upgrade"), "websocket")
        && has_token(header(req, "connection"), "upgrade");
    if !upgrade {
        return Decision::Refuse(
            426,
            "this is a websocket policy server (openpi protocol); GET /healthz for health".into(),
        );
    }
    if header(req, "sec-websocket-version") != Some("13") {
        return Decision::Refuse(426, "only websocket version 13 is supported".into());
    }
    let Some(key) = header(req, "sec-websocket-key") else {
        return Decision::Refuse(400, "missing Sec-WebSocket-Key".into());
    };
    if let Some(expected) = api_key {
        let given = header(req, "x-api-key").or_else(|| {
            header(req, "authorization").and_then(|a| {
                let (scheme, rest) = a.split_once(' ')?;
                (scheme.eq_ignore_ascii_case("bearer") || scheme.eq_ignore_ascii_case("api-key"))
                    .then(|| rest.trim())
            })
        });
        match given {
            None => {
                return Decision::Refuse(
                    401,
                    "an API key is required (Authorization: Bearer <key>)".into(),
                )
            }
            Some(g) if !keys_match(g, expected) => {
                return Decision::Refuse(401, "wrong API key".into())
            }
            Some(_) => {}
        }
    }
    Decision::Accept(key.to_owned())
}

/// Compares in time independent of where the keys differ (`subtle`), so the time
/// taken does not tell an attacker how much of a guessed key is right. Only the
/// length may show.
fn keys_match(given: &str, expected: &str) -> bool {
    given.as_bytes().ct_eq(expected.as_bytes()).into()
}

#[cfg(test)]
mod tests {
    use super::*;

    async fn run(req: &str, key: Option<&str>) -> (Outcome, String) {
        let (mut client, mut server) = tokio::io::duplex(64 * 1024);
        client.write_all(req.as_bytes()).await.unwrap();
        let out = handshake(&mut server, key).await.unwrap();
        drop(server);
        let mut resp = String::new();
        client.read_to_string(&mut resp).await.unwrap();
        (out, resp)
    }

    const UPGRADE: &str =
        "GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: keep-alive, Upgrade\r\n\
        Sec-WebSocket-Version: 13\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n";

    #[tokio::test]
    async fn health_and_upgrade() {
        let (o, r) = run("GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n", Some("k")).await;
        assert!(matches!(o, Outcome::Health));
        assert!(
            r.starts_with("HTTP/1.1 200 OK") && r.ends_with("OK\n"),
            "{r}"
        );
        let (o, r) = run(&format!("{UPGRADE}\r\nextra"), None).await;
        assert!(matches!(o, Outcome::Upgrade(ref rest) if rest == b"extra"));
        // RFC 6455's example key and accept value.
        assert!(
            r.contains("Sec-WebSocket-Accept: s3pPLMBiTxaQ9kYGzzhZRbK+xOo="),
            "{r}"
        );
        let (o, _) = run("GET / HTTP/1.1\r\nHost: x\r\n\r\n", None).await;
        assert!(matches!(o, Outcome::Rejected(426, _)));
        let (o, _) = run("POST / HTTP/1.1\r\n\r\n", None).await;
        assert!(matches!(o, Outcome::Rejected(405, _)));
        let (o, _) = run("\x16\x03\x01 garbage\r\n\r\n", None).await;
        assert!(matches!(o, Outcome::Rejected(400, _)));
    }

    #[tokio::test]
    async fn api_key_forms() {
        for (h, ok) in [
            ("Authorization: Bearer s3cret\r\n", true),
            ("Authorization: Api-Key s3cret\r\n", true),
            ("x-api-key: s3cret\r\n", true),
            ("Authorization: Bearer wrong\r\n", false),
            ("", false),
        ] {
            let (o, r) = run(&format!("{UPGRADE}{h}\r\n"), Some("s3cret")).await;
            assert_eq!(matches!(o, Outcome::Upgrade(_)), ok, "{h}: {r}");
            if !ok {
                assert!(r.starts_with("HTTP/1.1 401"), "{r}");
            }
        }
    }
}
