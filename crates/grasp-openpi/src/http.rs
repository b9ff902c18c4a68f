//! The HTTP side of the policy server's port: the websocket upgrade, `GET /healthz`, and the
//! API key check, before any websocket frame.
//!
//! openpi serves `GET /healthz` on the policy port through websockets'
//! `process_request` hook, answering `200 OK` to it and passing every other request
//! to the websocket handshake. The server reads the request head itself (bounded in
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
pub const MAX_HEAD: usize = 16 * 1024;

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

/// The most headers a request head may have.
const MAX_HEADERS: usize = 48;

/// A request head read whole (or refused while reading it).
#[derive(Debug)]
pub(crate) struct Head {
    /// Everything read so far; the head is `buf[..len]`, the rest belongs to the
    /// websocket.
    buf: Vec<u8>,
    len: usize,
    /// What to answer.
    pub(crate) decision: Decision,
}

/// Reads the request head from `stream`, answers it, and tells what happened.
#[cfg(test)]
pub(crate) async fn handshake<S>(stream: &mut S, api_key: Option<&str>) -> std::io::Result<Outcome>
where
    S: tokio::io::AsyncRead + tokio::io::AsyncWrite + Unpin,
{
    match read_head(stream, api_key).await? {
        Some(head) => respond(stream, head).await,
        None => Ok(closed_early()),
    }
}

/// What a peer that left inside its request head gets.
pub(crate) fn closed_early() -> Outcome {
    Outcome::Rejected(0, "connection closed during the request head".into())
}

/// Reads the request head (at most [`MAX_HEAD`] bytes) and decides the answer;
/// `None` when the peer closes first. The caller bounds it in time.
pub(crate) async fn read_head<S>(
    stream: &mut S,
    api_key: Option<&str>,
) -> std::io::Result<Option<Head>>
where
    S: tokio::io::AsyncRead + Unpin,
{
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 2048];
    loop {
        let n = stream.read(&mut chunk).await?;
        if n == 0 {
            return Ok(None);
        }
        buf.extend_from_slice(&chunk[..n]);
        if let Some((len, decision)) = parse_head(&buf, api_key) {
            return Ok(Some(Head { buf, len, decision }));
        }
    }
}

/// Parses what has arrived of a request head: `None` while it is incomplete and
/// under [`MAX_HEAD`], else its length and the answer. Never panics, whatever the
/// bytes (fuzzed: `fuzz/fuzz_targets/http_head.rs`).
pub fn parse_head(buf: &[u8], api_key: Option<&str>) -> Option<(usize, Decision)> {
    let mut headers = [httparse::EMPTY_HEADER; MAX_HEADERS];
    let mut req = httparse::Request::new(&mut headers);
    Some(match req.parse(buf) {
        Ok(httparse::Status::Complete(len)) => (len, decide(&req, api_key)),
        Ok(httparse::Status::Partial) if buf.len() < MAX_HEAD => return None,
        Ok(httparse::Status::Partial) => (
            buf.len(),
            Decision::Refuse(
                431,
                format!("request head too large: the bank accepts at most {MAX_HEAD} bytes"),
            ),
        ),
        Err(httparse::Error::TooManyHeaders) => (
            buf.len(),
            Decision::Refuse(
                431,
                format!("too many headers: the bank accepts at most {MAX_HEADERS}"),
            ),
        ),
        Err(e) => (
            buf.len(),
            Decision::Refuse(400, format!("bad HTTP request: {e}")),
        ),
    })
}

/// Writes the answer to a head read by [`read_head`]. The caller bounds it in time.
pub(crate) async fn respond<S>(stream: &mut S, head: Head) -> std::io::Result<Outcome>
where
    S: tokio::io::AsyncWrite + Unpin,
{
    let Head {
        mut buf,
        len: head_len,
        decision,
    } = head;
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

/// The answer to a request head.
#[derive(Debug)]
pub enum Decision {
    /// `GET /healthz` (`true` for HEAD: no body).
    Health(bool),
    /// This status and reason.
    Refuse(u16, String),
    /// A websocket upgrade with this `Sec-WebSocket-Key`.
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
        // An empty or blank key is no key: neither a header holding one nor a
        // configured one (the server never passes one; refused here all the same).
        let given = header(req, "x-api-key")
            .filter(|k| !k.is_empty())
            .or_else(|| {
                header(req, "authorization").and_then(|a| {
                    let (scheme, rest) = a.split_once(' ').unwrap_or((a, ""));
                    (scheme.eq_ignore_ascii_case("bearer")
                        || scheme.eq_ignore_ascii_case("api-key"))
                    .then(|| rest.trim())
                })
            })
            .filter(|k| !k.is_empty());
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
    !expected.trim().is_empty() && bool::from(given.as_bytes().ct_eq(expected.as_bytes()))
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

    #[tokio::test]
    async fn blank_keys_never_match() {
        // A blank configured key (the server turns it into no key; refused here
        // all the same) and an empty or blank presented one.
        for (configured, h) in [
            ("", "x-api-key:\r\n"),
            ("", "Authorization: Bearer \r\n"),
            ("  ", "x-api-key:   \r\n"),
            ("s3cret", "x-api-key:\r\n"),
            ("s3cret", "Authorization: Api-Key\r\n"),
        ] {
            let (o, r) = run(&format!("{UPGRADE}{h}\r\n"), Some(configured)).await;
            assert!(
                matches!(o, Outcome::Rejected(401, _)),
                "key {configured:?}, header {h:?}: {r}"
            );
        }
    }
}
