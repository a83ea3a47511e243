//! Live alerts over Server-Sent Events: delivery within a second, only the caller's persons,
//! resumption with Last-Event-ID, the stream limit, and, on Postgres, an alert raised through
//! one store reaching the streams of two other portal replicas (LISTEN/NOTIFY).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use carebridge_portal::PortalConfig;
use common::*;
use futures_util::StreamExt;
use reqwest::StatusCode;
use serde_json::Value;
use std::time::{Duration, Instant};
use tokio_util::sync::CancellationToken;

/// A minimal SSE reader over a real HTTP response.
struct Sse {
    body: std::pin::Pin<Box<dyn futures_util::Stream<Item = reqwest::Result<bytes::Bytes>> + Send>>,
    buf: String,
}

impl Sse {
    async fn open(
        base: &str,
        token: &str,
        last_event_id: Option<i64>,
    ) -> Result<Sse, (StatusCode, Value)> {
        let mut req = reqwest::Client::new()
            .get(format!("{base}/v1/alerts/stream"))
            .bearer_auth(token);
        if let Some(id) = last_event_id {
            req = req.header("last-event-id", id.to_string());
        }
        let resp = req.send().await.unwrap();
        if resp.status() != StatusCode::OK {
            let status = resp.status();
            return Err((status, resp.json().await.unwrap()));
        }
        assert!(resp.headers()["content-type"]
            .to_str()
            .unwrap()
            .starts_with("text/event-stream"));
        Ok(Sse {
            body: Box::pin(resp.bytes_stream()),
            buf: String::new(),
        })
    }

    /// The next `alert` event (id, data), or `None` within `wait`.
    async fn next(&mut self, wait: Duration) -> Option<(i64, Value)> {
        let deadline = tokio::time::Instant::now() + wait;
        loop {
            if let Some(end) = self.buf.find("\n\n") {
                let block: String = self.buf.drain(..end + 2).collect();
                let (mut id, mut data, mut event) = (None, None, None);
                for line in block.lines() {
                    if let Some(v) = line.strip_prefix("id:") {
                        id = v.trim().parse().ok();
                    }
                    if let Some(v) = line.strip_prefix("data:") {
                        data = serde_json::from_str(v.trim()).ok();
                    }
                    if let Some(v) = line.strip_prefix("event:") {
                        event = Some(v.trim().to_string());
                    }
                }
                if event.as_deref() == Some("alert") {
                    return Some((id.unwrap(), data.unwrap()));
                }
                continue; // a keep-alive comment
            }
            match tokio::time::timeout_at(deadline, self.body.next()).await {
                Ok(Some(Ok(chunk))) => self.buf.push_str(&String::from_utf8_lossy(&chunk)),
                _ => return None,
            }
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn new_alerts_arrive_within_a_second_and_a_reconnect_gets_what_it_missed() {
    let h = start(false).await;
    let carol = h.login("carol").await;
    let mut live = Sse::open(&h.base, &carol, None).await.unwrap();
    // Bea's alert is not Carol's business; Ada's is.
    raise(h.store.as_ref(), h.bea, h.bea_robot, DAY0 + 300 * MIN).await;
    let t0 = Instant::now();
    let ada = raise(h.store.as_ref(), h.ada, h.ada_robot, DAY0 + 301 * MIN).await;
    let (id, change) = live.next(Duration::from_secs(5)).await.expect("the alert");
    assert!(
        t0.elapsed() < Duration::from_secs(1),
        "took {:?}",
        t0.elapsed()
    );
    assert_eq!(change["kind"], "raised");
    assert_eq!(change["alert"]["id"], ada.to_string());
    assert_eq!(change["event_id"], id);
    // It is stored before it is shown.
    assert!(h.store.alert(ada).await.unwrap().is_some());

    // Changes are events too: acknowledging shows up on the stream.
    h.store
        .acknowledge_alert(ada, "carol", DAY0 + 302 * MIN)
        .await
        .unwrap();
    let (ack_id, change) = live.next(Duration::from_secs(5)).await.unwrap();
    assert_eq!(change["kind"], "acknowledged");
    assert!(ack_id > id);
    drop(live);

    // Offline for a while: two alerts happen, then the client reconnects with Last-Event-ID.
    let missed1 = raise(h.store.as_ref(), h.ada, h.ada_robot, DAY0 + 310 * MIN).await;
    let missed2 = raise(h.store.as_ref(), h.ada, h.ada_robot, DAY0 + 311 * MIN).await;
    let mut again = Sse::open(&h.base, &carol, Some(ack_id)).await.unwrap();
    let (_, a) = again.next(Duration::from_secs(5)).await.unwrap();
    let (_, b) = again.next(Duration::from_secs(5)).await.unwrap();
    assert_eq!(a["alert"]["id"], missed1.to_string());
    assert_eq!(b["alert"]["id"], missed2.to_string());
    assert!(
        again.next(Duration::from_millis(300)).await.is_none(),
        "nothing else, nothing twice"
    );

    let (status, e) = match Sse::open(&h.base, &carol, None).await {
        Ok(_) => (StatusCode::OK, Value::Null),
        Err(x) => x,
    };
    assert_eq!(status, StatusCode::OK, "{e}");
    let bad = reqwest::Client::new()
        .get(format!("{}/v1/alerts/stream", h.base))
        .bearer_auth(&carol)
        .header("last-event-id", "yesterday")
        .send()
        .await
        .unwrap();
    assert_eq!(bad.status(), StatusCode::UNPROCESSABLE_ENTITY);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn live_streams_are_limited() {
    let h = start_with(
        false,
        PortalConfig {
            max_live_streams: 1,
            ..Default::default()
        },
    )
    .await;
    let carol = h.login("carol").await;
    let first = Sse::open(&h.base, &carol, None).await.unwrap();
    let Err((status, body)) = Sse::open(&h.base, &carol, None).await else {
        panic!("a second stream was allowed")
    };
    assert_eq!(status, StatusCode::TOO_MANY_REQUESTS);
    assert_eq!(body["code"], "too_many_requests");
    drop(first);
    // The slot frees when the client goes (the stream's task notices within its poll).
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        match Sse::open(&h.base, &carol, None).await {
            Ok(_) => break,
            Err(_) if Instant::now() < deadline => {
                tokio::time::sleep(Duration::from_millis(100)).await
            }
            Err(e) => panic!("the slot never freed: {e:?}"),
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_alert_reaches_every_portal_replica_on_postgres() {
    let h = start(true).await;
    // Two more portal replicas, each with its own pool and listener on the same database, and a
    // third store standing in for a recognizer in another process.
    let url = h.store_url().await;
    let shutdown = CancellationToken::new();
    let one = serve(
        carebridge_store::open(&url, 4).unwrap(),
        PortalConfig::default(),
        shutdown.clone(),
    )
    .await;
    let two = serve(
        carebridge_store::open(&url, 4).unwrap(),
        PortalConfig::default(),
        shutdown.clone(),
    )
    .await;
    let recognizer = carebridge_store::open(&url, 2).unwrap();
    let carol = h.login("carol").await;
    let mut a = Sse::open(&one, &carol, None).await.unwrap();
    let mut b = Sse::open(&two, &carol, None).await.unwrap();
    let t0 = Instant::now();
    let id = raise(recognizer.as_ref(), h.ada, h.ada_robot, DAY0 + 400 * MIN).await;
    let (_, on_one) = a.next(Duration::from_secs(5)).await.expect("replica one");
    let (_, on_two) = b.next(Duration::from_secs(5)).await.expect("replica two");
    assert!(
        t0.elapsed() < Duration::from_secs(1),
        "took {:?}",
        t0.elapsed()
    );
    assert_eq!(on_one["alert"]["id"], id.to_string());
    assert_eq!(on_two["alert"]["id"], id.to_string());
    shutdown.cancel();
}
