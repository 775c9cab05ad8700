//! Both transport backends carry messages intact, never block a sender on a full
//! receiver, and account for what they drop.

use deadend_common::net::transport::{Backend, Topic, Transport, TransportConfig, ZenohConfig};
use std::time::{Duration, Instant};

use deadend_common::testkit::{free_port, unique_namespace};

fn ipc_config(tag: &str, depth: usize) -> TransportConfig {
    TransportConfig {
        backend: Backend::Ipc,
        namespace: unique_namespace(tag),
        queue_depth: depth,
        max_message_bytes: 64 << 10,
        ..Default::default()
    }
}

/// A listening and a connecting zenoh config on a fresh loopback port.
fn zenoh_pair(tag: &str) -> (TransportConfig, TransportConfig) {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let base = TransportConfig {
        backend: Backend::Zenoh,
        namespace: unique_namespace(tag),
        queue_depth: 16,
        max_message_bytes: 64 << 10,
        ..Default::default()
    };
    let listen = TransportConfig {
        zenoh: ZenohConfig {
            listen: vec![endpoint.clone()],
            ..Default::default()
        },
        ..base.clone()
    };
    let connect = TransportConfig {
        zenoh: ZenohConfig {
            connect: vec![endpoint],
            ..Default::default()
        },
        ..base
    };
    (listen, connect)
}

fn message(i: u32, len: usize) -> Vec<u8> {
    (0..len)
        .map(|k| (k as u32 ^ i.wrapping_mul(2654435761)) as u8)
        .collect()
}

fn round_trip(rx_cfg: &TransportConfig, tx_cfg: &TransportConfig) {
    let rx = Transport::open(rx_cfg).unwrap();
    let tx = Transport::open(tx_cfg).unwrap();
    let mut sub = rx.subscriber(Topic::Transitions(2)).unwrap();
    let mut publisher = tx.publisher(Topic::Transitions(2)).unwrap();
    assert!(
        publisher
            .wait_for_receivers(Duration::from_secs(10))
            .unwrap()
    );
    // A message on another shard's topic must not arrive here.
    let mut other = tx.publisher(Topic::Transitions(3)).unwrap();
    other.send(b"not for shard 2").unwrap();
    let n = 10u32;
    for i in 0..n {
        let m = message(i, 1000 + 37 * i as usize);
        publisher
            .send_with(m.len(), |buf| buf.copy_from_slice(&m))
            .unwrap();
        // Stay inside the receiver's queue so nothing may be dropped.
        let got = sub
            .recv_timeout_with(Duration::from_secs(10), |b| b.to_vec())
            .unwrap()
            .expect("message arrives");
        assert_eq!(got, m, "message {i}");
    }
    assert_eq!(sub.received(), n as u64);
    assert!(sub.try_recv_with(|b| b.len()).unwrap().is_none());
    let too_big = vec![0u8; (64 << 10) + 1];
    assert!(publisher.send(&too_big).is_err());
}

#[test]
fn ipc_carries_messages_intact() {
    let cfg = ipc_config("rt", 8);
    round_trip(&cfg, &cfg);
}

#[test]
fn zenoh_carries_messages_intact_over_loopback() {
    let (listen, connect) = zenoh_pair("rt");
    round_trip(&listen, &connect);
}

#[test]
fn ipc_sender_never_blocks_on_a_full_receiver_and_counts_drops() {
    let cfg = ipc_config("bp", 4);
    let t = Transport::open(&cfg).unwrap();
    let mut sub = t.subscriber(Topic::Transitions(0)).unwrap();
    let mut publisher = t.publisher(Topic::Transitions(0)).unwrap();
    let start = Instant::now();
    let mut delivered = 0;
    for i in 0..1000u32 {
        if publisher.send(&message(i, 4096)).unwrap() {
            delivered += 1;
        }
    }
    assert!(start.elapsed() < Duration::from_secs(5), "sender blocked");
    assert_eq!(publisher.sent(), 1000);
    assert_eq!(publisher.undelivered(), 1000 - delivered);
    assert!(delivered <= 4, "queue depth 4 but {delivered} delivered");
    let mut queued = 0;
    while sub.try_recv_with(|_| ()).unwrap().is_some() {
        queued += 1;
    }
    assert_eq!(queued, delivered);
}

#[test]
fn nothing_is_delivered_without_a_subscriber_and_that_is_counted() {
    let cfg = ipc_config("nosub", 4);
    let t = Transport::open(&cfg).unwrap();
    let mut publisher = t.publisher(Topic::Samples(0)).unwrap();
    assert!(!publisher.has_receivers().unwrap());
    assert!(!publisher.send(b"hello").unwrap());
    assert_eq!(publisher.undelivered(), 1);
}

#[test]
fn zenoh_client_mode_reaches_a_listening_peer() {
    let (listen, mut connect) = zenoh_pair("client");
    connect.zenoh.mode = deadend_common::net::transport::ZenohMode::Client;
    round_trip(&listen, &connect);
    // A client with nowhere to connect to is refused up front.
    connect.zenoh.connect.clear();
    let e = Transport::open(&connect).err().unwrap().to_string();
    assert!(e.contains("client mode needs"), "{e}");
}
