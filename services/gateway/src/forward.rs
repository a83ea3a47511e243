//! One granted `tcpip-forward`: a listener on the gateway's internal address; each connection
//! to it becomes a `forwarded-tcpip` channel to the robot, bytes copied both ways.

use crate::shared::Shared;
use russh::server::Handle;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use tokio::net::TcpListener;
use tokio_util::sync::CancellationToken;

/// The copy buffer each way per forwarded connection (tokio's default is 8 KiB; SSH packets
/// carry up to 32 KiB).
const COPY_BUFFER: usize = 64 * 1024;

/// A forward the connection holds: its store row and the token that stops its listener.
#[derive(Debug)]
pub struct Forward {
    pub tunnel_id: i64,
    pub stop: CancellationToken,
}

/// Accepts on `listener` until `stop`, carrying each connection through the robot's session.
pub async fn run(
    shared: Arc<Shared>,
    listener: TcpListener,
    handle: Handle,
    address: String,
    port: u32,
    stop: CancellationToken,
) {
    let active = Arc::new(AtomicUsize::new(0));
    let max = shared.config.max_connections_per_forward;
    loop {
        let (mut tcp, peer) = tokio::select! {
            _ = stop.cancelled() => return,
            accepted = listener.accept() => match accepted {
                Ok(a) => a,
                Err(e) => {
                    tracing::warn!(error = %e, "tunnel listener failed");
                    return;
                }
            },
        };
        if active.load(Ordering::SeqCst) >= max {
            tracing::warn!(port, max, "tunnel connection refused: too many open");
            continue;
        }
        let _ = tcp.set_nodelay(true);
        let channel = match handle
            .channel_open_forwarded_tcpip(
                address.clone(),
                port,
                peer.ip().to_string(),
                u32::from(peer.port()),
            )
            .await
        {
            Ok(c) => c,
            Err(e) => {
                tracing::debug!(error = %e, "the robot refused a forwarded connection");
                continue;
            }
        };
        shared.metrics.forwarded_connections.inc();
        active.fetch_add(1, Ordering::SeqCst);
        let (active, stop) = (active.clone(), stop.clone());
        tokio::spawn(async move {
            let mut stream = channel.into_stream();
            tokio::select! {
                _ = stop.cancelled() => {}
                _ = tokio::io::copy_bidirectional_with_sizes(&mut tcp, &mut stream, COPY_BUFFER, COPY_BUFFER) => {}
            }
            active.fetch_sub(1, Ordering::SeqCst);
        });
    }
}
