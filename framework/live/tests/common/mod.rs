//! A Foxglove WebSocket client for the tests and the benchmark, written from the
//! protocol's specification (ws-protocol, subprotocol `foxglove.sdk.v1`): the handshake's
//! request, and a reader that subscribes to every channel advertised. Shared by
//! `framework/live/tests/tap.rs`, `framework/live/benches/live.rs` and `tests/live.rs`.
#![allow(dead_code)]

use std::net::TcpStream;
use std::time::{Duration, Instant};
use tungstenite::handshake::client::generate_key;
use tungstenite::http::Request;

/// The upgrade request to `ws://127.0.0.1:PORT/`, offering the SDK's subprotocol.
pub fn request(port: u16) -> Request<()> {
    Request::builder()
        .uri(format!("ws://127.0.0.1:{port}/"))
        .header("Host", format!("127.0.0.1:{port}"))
        .header("Connection", "Upgrade")
        .header("Upgrade", "websocket")
        .header("Sec-WebSocket-Version", "13")
        .header("Sec-WebSocket-Key", generate_key())
        .header("Sec-WebSocket-Protocol", "foxglove.sdk.v1")
        .body(())
        .unwrap()
}

/// The `subscribe` operation for (subscription id, channel id) pairs.
pub fn subscribe_op(ids: &[(u32, u64)]) -> String {
    let subs: Vec<serde_json::Value> = ids.iter().map(|(s, c)| serde_json::json!({"id": s, "channelId": c})).collect();
    serde_json::json!({"op": "subscribe", "subscriptions": subs}).to_string()
}

/// A thread that connects to 127.0.0.1:`port`, subscribes to every channel advertised and
/// reads until the server goes (or `bound`): the binary frames it read.
pub fn subscribing_reader(port: u16, bound: Duration) -> std::thread::JoinHandle<u64> {
    std::thread::spawn(move || {
        let stream = TcpStream::connect(("127.0.0.1", port)).unwrap();
        stream.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
        let (mut ws, _) = tungstenite::client(request(port), stream).unwrap();
        let (mut n, t0) = (0u64, Instant::now());
        while let Ok(m) = ws.read() {
            match m {
                tungstenite::Message::Text(t) if t.contains("\"advertise\"") => {
                    let v: serde_json::Value = serde_json::from_str(&t).unwrap();
                    let ids: Vec<(u32, u64)> = v["channels"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|c| (c["id"].as_u64().unwrap() as u32, c["id"].as_u64().unwrap()))
                        .collect();
                    ws.send(tungstenite::Message::Text(subscribe_op(&ids).into())).unwrap();
                }
                tungstenite::Message::Binary(_) => n += 1,
                _ => {}
            }
            if t0.elapsed() > bound {
                break;
            }
        }
        n
    })
}
