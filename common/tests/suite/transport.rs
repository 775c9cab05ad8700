//! Both transport backends carry messages intact, never block a sender on a full
//! receiver, and account for what they drop.

use deadend_common::net::transport::{Backend, Topic, Transport, TransportConfig, ZenohConfig};
use std::time::{Duration, Instant};

use deadend_common::testkit::{free_port, unique_namespace, zenoh_side};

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
        zenoh: zenoh_side(true, &endpoint),
        ..base.clone()
    };
    let connect = TransportConfig {
        zenoh: zenoh_side(false, &endpoint),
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

/// A full zenoh subscriber queue drops what arrives and counts it; it does not hold back
/// the session's link, so the process's other topics keep arriving. Before, zenoh's
/// blocking FIFO handler parked the session's receive task: a shard whose transitions
/// queue was full while its rate limiter waited for the learner never heard the
/// learner's credits again, and a 64-actor fleet stalled for good.
#[test]
fn zenoh_full_subscriber_queue_drops_and_the_session_hears_its_other_topics() {
    let (listen, connect) = zenoh_pair("hol");
    let shard = Transport::open(&listen).unwrap();
    let actors = Transport::open(&connect).unwrap();
    let mut transitions = shard.subscriber(Topic::Transitions(0)).unwrap();
    let mut credits = shard.subscriber(Topic::Credits(0)).unwrap();
    let mut to_shard = actors.publisher(Topic::Transitions(0)).unwrap();
    let mut credit_out = actors.publisher(Topic::Credits(0)).unwrap();
    assert!(
        to_shard
            .wait_for_receivers(Duration::from_secs(10))
            .unwrap()
    );
    assert!(
        credit_out
            .wait_for_receivers(Duration::from_secs(10))
            .unwrap()
    );
    // Ten times the queue's depth (16), none read.
    let sent = 160;
    for i in 0..sent {
        to_shard.send(&message(i, 4096)).unwrap();
    }
    // A credit sent after them arrives (again each 100 ms: zenoh's own sender may drop
    // under the burst).
    let heard = (0..100).any(|_| {
        credit_out.send(b"credit").unwrap();
        credits
            .recv_timeout_with(Duration::from_millis(100), |b| b == b"credit")
            .unwrap()
            .unwrap_or(false)
    });
    assert!(heard, "a full transitions queue held back the credits");
    let mut queued = 0;
    while transitions.try_recv_with(|_| ()).unwrap().is_some() {
        queued += 1;
    }
    assert_eq!(queued, 16, "the queue holds its depth");
    let overflowed = transitions.overflowed();
    assert!(
        overflowed >= 1 && queued + overflowed <= sent as u64,
        "{overflowed} counted as dropped on arrival, {queued} queued, {sent} sent"
    );
    // Read out, the queue takes messages again.
    to_shard.send(&message(999, 64)).unwrap();
    let again = transitions
        .recv_timeout_with(Duration::from_secs(10), |b| b.len())
        .unwrap();
    assert_eq!(again, Some(64));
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

/// The certificates `deploy/certs.sh` makes, in a fresh folder; `None` (a skip) without
/// openssl outside CI.
fn certificates(roles: &[&str]) -> Option<tempfile::TempDir> {
    let dir = tempfile::tempdir().unwrap();
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/certs.sh");
    let out = std::process::Command::new("bash")
        .arg(&script)
        .arg(dir.path())
        .args(roles)
        .output()
        .expect("bash runs");
    if !out.status.success() {
        let why = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(
            std::env::var_os("CI").is_none(),
            "deploy/certs.sh failed in CI: {why}"
        );
        eprintln!("skipped: deploy/certs.sh failed ({why})");
        return None;
    }
    Some(dir)
}

/// Two sessions over mutual TLS send large messages both ways at once, thousands of
/// them: the load under which unpatched zenoh-link-tls 1.10.2 raced its reading and
/// writing tasks on one rustls connection and crashed the process (upstream zenoh
/// #2557; the patch in common/third_party/zenoh-link-tls). Every message that arrives is
/// intact, and both sessions still carry a message each way afterwards.
#[test]
fn mutual_tls_carries_large_messages_both_ways_at_once() {
    use deadend_common::config::transport::ZenohTls;
    let Some(certs) = certificates(&["shard", "learner"]) else {
        return;
    };
    const SIZE: usize = 256 << 10;
    const COUNT: u32 = 2000;
    let endpoint = format!("tls/127.0.0.1:{}", free_port());
    let base = TransportConfig {
        backend: Backend::Zenoh,
        namespace: unique_namespace("tls-stress"),
        queue_depth: 64,
        max_message_bytes: SIZE + 8,
        ..Default::default()
    };
    let side = |listen: bool, role: &str| TransportConfig {
        zenoh: ZenohConfig {
            tls: Some(ZenohTls::in_dir(certs.path(), role)),
            ..zenoh_side(listen, &endpoint)
        },
        ..base.clone()
    };
    let shard = Transport::open(&side(true, "shard")).unwrap();
    let learner = Transport::open(&side(false, "learner")).unwrap();
    let t0 = Instant::now();
    // Each side sends on its topic and receives the other's, all four at once.
    let run = |tx: &Transport, rx: &Transport, topic_out: Topic, topic_in: Topic| {
        let publisher = tx.publisher(topic_out).unwrap();
        let sub = rx.subscriber(topic_in).unwrap();
        (
            publisher
                .wait_for_receivers(Duration::from_secs(20))
                .unwrap(),
            publisher,
            sub,
        )
    };
    let (ready_a, mut to_learner, mut at_learner) =
        run(&shard, &learner, Topic::Samples(0), Topic::Samples(0));
    let (ready_b, mut to_shard, mut at_shard) =
        run(&learner, &shard, Topic::Credits(0), Topic::Credits(0));
    assert!(ready_a && ready_b, "the sessions found each other over TLS");
    let send = |p: &mut deadend_common::net::transport::Publisher, tag: u32| {
        for i in 0..COUNT {
            let m = message(i ^ tag, SIZE);
            p.send_with(SIZE + 4, |buf| {
                buf[..4].copy_from_slice(&i.to_le_bytes());
                buf[4..].copy_from_slice(&m);
            })
            .unwrap();
        }
    };
    let receive = |s: &mut deadend_common::net::transport::Subscriber, tag: u32| -> u32 {
        let mut intact = 0;
        let deadline = Instant::now() + Duration::from_secs(120);
        while Instant::now() < deadline {
            let Some(ok) = s
                .recv_timeout_with(Duration::from_secs(5), |b| {
                    let i = u32::from_le_bytes(b[..4].try_into().unwrap());
                    assert_eq!(b.len(), SIZE + 4);
                    assert!(b[4..] == message(i ^ tag, SIZE)[..], "message {i} damaged");
                    i + 1 == COUNT
                })
                .unwrap()
            else {
                break; // 5 s of silence: the senders are done
            };
            intact += 1;
            if ok {
                break;
            }
        }
        intact
    };
    let (got_learner, got_shard) = std::thread::scope(|s| {
        s.spawn(|| send(&mut to_learner, 0xA));
        s.spawn(|| send(&mut to_shard, 0xB));
        let a = s.spawn(|| receive(&mut at_learner, 0xA));
        let b = s.spawn(|| receive(&mut at_shard, 0xB));
        (a.join().unwrap(), b.join().unwrap())
    });
    eprintln!(
        "{got_learner} and {got_shard} of {COUNT} messages of {} KiB each way arrived intact in {:.1} s",
        SIZE >> 10,
        t0.elapsed().as_secs_f64()
    );
    assert!(got_learner > COUNT / 10 && got_shard > COUNT / 10);
    // Both sessions survived the storm: one more message each way.
    for (p, s, tag) in [
        (&mut to_learner, &mut at_learner, 0xA),
        (&mut to_shard, &mut at_shard, 0xB),
    ] {
        let m = message(COUNT ^ tag, SIZE);
        p.send_with(SIZE + 4, |buf| {
            buf[..4].copy_from_slice(&COUNT.to_le_bytes());
            buf[4..].copy_from_slice(&m);
        })
        .unwrap();
        // Stragglers of the storm may come first.
        let deadline = Instant::now() + Duration::from_secs(20);
        let mut arrived = false;
        while !arrived && Instant::now() < deadline {
            arrived = s
                .recv_timeout_with(Duration::from_secs(1), |b| b[4..] == m[..])
                .unwrap()
                .unwrap_or(false);
        }
        assert!(
            arrived,
            "the session still carries messages after the storm"
        );
    }
}
