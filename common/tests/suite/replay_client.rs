//! The learner's replay client when a shard restarts or falls silent, against fake
//! shards on `ipc`:
//! - once a shard's new run is heard, the old run's batches are not used, the new run's
//!   batches are taken from its first one on, and the credit counts in the new run's
//!   numbering. Before, a restarted shard's batches were dropped as stale up to the old
//!   run's batch number while the learner waited on them, and training stalled;
//! - a learner batch whose shard mix counted on a shard that then went silent is drawn
//!   again among the live shards. Before, it waited for that shard forever;
//! - batches lost on the way take no room in the credit window. Before, once every batch
//!   in flight was lost the window stayed shut and the stream stopped for good.

use deadend_common::net::replay_client::{ReplayClient, ReplayClientConfig};
use deadend_common::net::transport::{
    Backend, Publisher, Subscriber, Topic, Transport, TransportConfig,
};
use deadend_common::testkit::{record, record_index, unique_namespace};
use deadend_common::wire::credit::Credit;
use deadend_common::wire::sample_batch::{
    SampleBatchHeader, encode_sample_batch, sample_batch_len,
};
use std::time::{Duration, Instant};

const ITEMS: usize = 4;
const WINDOW: u32 = 2;

/// Sends batch `seq` of shard 0's run `epoch`: `ITEMS` records numbered
/// `epoch·1000 + seq·10 + k`.
fn send_batch(samples: &mut Publisher, epoch: u64, seq: u64) {
    send(samples, 0, epoch, seq, ITEMS);
}

/// Sends a sample batch of `count` items (0: a status report) as shard `shard`.
fn send(samples: &mut Publisher, shard: u32, epoch: u64, seq: u64, count: usize) {
    let header = SampleBatchHeader {
        shard,
        epoch,
        seq,
        shard_size: 1_000,
        count: count as u32,
        beta: 0.0,
        prioritized: false,
    };
    let records: Vec<_> = (0..count as u32)
        .map(|k| record(epoch as u32 * 1000 + seq as u32 * 10 + k))
        .collect();
    let (keys, probs) = (vec![7u64; count], vec![1e-3; count]);
    samples
        .send_with(sample_batch_len(count), |buf| {
            encode_sample_batch(&header, &keys, &probs, records.iter(), buf)
        })
        .unwrap();
}

fn ipc(tag: &str) -> Transport {
    Transport::open(&TransportConfig {
        backend: Backend::Ipc,
        namespace: unique_namespace(tag),
        ..Default::default()
    })
    .unwrap()
}

/// The next learner batch's record numbers (waits up to 5 s).
fn next(client: &mut ReplayClient) -> Vec<u32> {
    let batch = client
        .next_batch(Duration::from_secs(5))
        .unwrap()
        .expect("a learner batch within 5 s");
    batch.records.iter().map(record_index).collect()
}

fn numbered(epoch: u32, seq: u32) -> Vec<u32> {
    (0..ITEMS as u32)
        .map(|k| epoch * 1000 + seq * 10 + k)
        .collect()
}

/// A client of one shard with a `window`, the shard's sample publisher and the credit
/// subscriber it answers.
fn one_shard(tag: &str, window: u32) -> (Transport, Publisher, Subscriber, ReplayClient) {
    let transport = ipc(tag);
    let samples = transport.publisher(Topic::Samples(0)).unwrap();
    let credits = transport.subscriber(Topic::Credits(0)).unwrap();
    let client = ReplayClient::new(
        &transport,
        ReplayClientConfig {
            shards: 1,
            batch_size: ITEMS,
            window,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(samples.wait_for_receivers(Duration::from_secs(10)).unwrap());
    (transport, samples, credits, client)
}

#[test]
fn after_a_shard_restart_the_new_runs_batches_are_used_from_its_first_one() {
    let (_transport, mut samples, mut credits, mut client) =
        one_shard("replay-client-restart", WINDOW);

    // The first run, long under way: its batches are numbered from 500.
    send_batch(&mut samples, 1, 500);
    send_batch(&mut samples, 1, 501);
    assert_eq!(next(&mut client), numbered(1, 500));

    // The shard restarts (batch 501 of the old run still queued) and numbers from 0.
    send_batch(&mut samples, 2, 0);
    send_batch(&mut samples, 2, 1);
    assert_eq!(
        next(&mut client),
        numbered(2, 0),
        "the new run's first batch"
    );
    assert_eq!(next(&mut client), numbered(2, 1));
    assert_eq!(client.stats().batches_discarded, 1, "{:?}", client.stats());
    // Batches sent after that are not taken for stale.
    send_batch(&mut samples, 2, 2);
    assert_eq!(next(&mut client), numbered(2, 2));

    // The credit the new run gets counts in its own numbering: 3 batches used, a window
    // of 2 ahead. (Before, it granted up to batch 504.)
    let last = credit_where(&mut client, &mut credits, |c| {
        c.epoch == 2 && c.granted_until == 3 + WINDOW as u64
    })
    .expect("credits arrive");
    assert_eq!((last.epoch, last.granted_until), (2, 3 + WINDOW as u64));
}

#[test]
fn a_batch_counting_on_a_shard_that_went_silent_is_drawn_again_among_the_live() {
    let transport = ipc("replay-client-silent");
    let mut samples: Vec<Publisher> = (0..2)
        .map(|i| transport.publisher(Topic::Samples(i)).unwrap())
        .collect();
    let timeout = Duration::from_millis(300);
    let mut client = ReplayClient::new(
        &transport,
        ReplayClientConfig {
            shards: 2,
            batch_size: ITEMS,
            window: WINDOW,
            shard_timeout: timeout,
            seed: 3,
            ..Default::default()
        },
    )
    .unwrap();
    for s in &samples {
        assert!(s.wait_for_receivers(Duration::from_secs(10)).unwrap());
    }
    // Both shards report the same size, so the mix of 4 items counts on shard 1 unless
    // the draw gave shard 0 all of them (1 in 16); the seed is one where it does not.
    send(&mut samples[0], 0, 1, 0, 0);
    // Shard 1's last word: the client, which hears it after this, cannot count the shard
    // silent until `timeout` after it. (Measured from here, not from the loop's start:
    // on a loaded machine the steps between take time the client's clock already counts.)
    let last_word = Instant::now();
    send(&mut samples[1], 1, 1, 0, 0);
    client.poll().unwrap();
    assert!(
        client.try_next_batch().unwrap().is_none(),
        "nothing queued yet"
    );

    // Shard 1 falls silent; shard 0 holds two batches and keeps reporting.
    send(&mut samples[0], 0, 1, 0, ITEMS);
    send(&mut samples[0], 0, 1, 1, ITEMS);
    let start = Instant::now();
    let batch = loop {
        assert!(
            start.elapsed() < Duration::from_secs(5),
            "no learner batch 5 s after shard 1 fell silent: {:?}",
            client.stats()
        );
        send(&mut samples[0], 0, 1, 2, 0);
        if let Some(b) = client.next_batch(Duration::from_millis(20)).unwrap() {
            break b;
        }
    };
    assert!(
        last_word.elapsed() >= timeout,
        "drawn again before shard 1 was silent for {timeout:?}"
    );
    assert_eq!(batch.shards, vec![0; ITEMS], "only the live shard");
    assert_eq!(client.stats().redraws, 1, "{:?}", client.stats());
}

/// The newest credit the client sends within 5 s that satisfies `ok`.
fn credit_where(
    client: &mut ReplayClient,
    credits: &mut Subscriber,
    ok: impl Fn(&Credit) -> bool,
) -> Option<Credit> {
    let deadline = Instant::now() + Duration::from_secs(5);
    let mut last = None;
    while Instant::now() < deadline {
        client.poll().unwrap();
        while let Some(c) = credits.try_recv_with(Credit::from_bytes).unwrap() {
            last = Some(c.unwrap());
        }
        if last.as_ref().is_some_and(&ok) {
            return last;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    last
}

#[test]
fn batches_lost_on_the_way_do_not_hold_the_credit_window_shut() {
    let (_transport, mut samples, mut credits, mut client) = one_shard("replay-client-lost", 4);
    send_batch(&mut samples, 1, 0);
    send_batch(&mut samples, 1, 1);
    assert_eq!(next(&mut client), numbered(1, 0));
    assert_eq!(next(&mut client), numbered(1, 1));
    let open = credit_where(&mut client, &mut credits, |c| c.granted_until == 6);
    assert_eq!(open.map(|c| c.granted_until), Some(6), "2 used, 4 ahead");

    // Batches 2 to 5 are sent and lost, which spends the whole window; the shard's
    // status report then names batch 6 as its next.
    send(&mut samples, 0, 1, 6, 0);
    let reopened = credit_where(&mut client, &mut credits, |c| c.granted_until > 6);
    assert_eq!(
        reopened.map(|c| c.granted_until),
        Some(10),
        "the window opens past the 4 lost batches: {:?}",
        client.stats()
    );
    assert_eq!(client.stats().batches_lost, 4);
    send_batch(&mut samples, 1, 6);
    assert_eq!(next(&mut client), numbered(1, 6));
    // Past the lost batches, the window is 4 ahead of the first batch not used again.
    let after = credit_where(&mut client, &mut credits, |c| c.granted_until == 11);
    assert_eq!(after.map(|c| c.granted_until), Some(11));
    assert_eq!(client.stats().batches_lost, 4, "counted once");
}
