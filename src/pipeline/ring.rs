//! The bounded ring buffer between sync and the per-frame workers
//! (DESIGN.md, data flow): a crossbeam channel of fixed capacity whose
//! overload policy is named and counted (STYLE.md, after GStreamer's
//! `queue leaky=downstream`). Under [`Overload::DropOldest`] a producer never
//! waits: when the ring is full the oldest queued item is taken out and
//! counted, so the workers always get the freshest frame sets and memory
//! stays bounded by the capacity.

use crossbeam_channel::{Receiver, Sender, TrySendError, bounded};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

/// What a full ring does with a new item.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Overload {
    /// Take out (and count) the oldest queued item, then queue the new one:
    /// the producer never waits. The live default.
    DropOldest,
    /// Wait until a worker takes an item (back-pressure): nothing is lost.
    /// For unpaced replay, which has no real clock to fall behind.
    Block,
}

/// Counters shared by the producer and anyone reporting on the ring.
#[derive(Debug, Default)]
pub struct RingCounters {
    pushed: AtomicU64,
    dropped: AtomicU64,
}

impl RingCounters {
    /// Items offered to the ring so far.
    pub fn pushed(&self) -> u64 {
        self.pushed.load(Ordering::Relaxed)
    }

    /// Items taken out unprocessed because the ring was full
    /// ([`Overload::DropOldest`]).
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

/// The producer side of a ring; the workers hold [`RingProducer::receiver`]
/// clones. Dropping the producer closes the ring: workers drain what is
/// queued, then see the end.
#[derive(Debug)]
pub struct RingProducer<T> {
    tx: Sender<T>,
    rx: Receiver<T>,
    policy: Overload,
    counters: Arc<RingCounters>,
}

/// A ring of `capacity` items (at least 1) with overload `policy`.
pub fn ring<T>(capacity: usize, policy: Overload) -> RingProducer<T> {
    let (tx, rx) = bounded(capacity.max(1));
    RingProducer {
        tx,
        rx,
        policy,
        counters: Arc::new(RingCounters::default()),
    }
}

impl<T> RingProducer<T> {
    /// Queue `item`. Returns the items dropped to make room (oldest first;
    /// empty unless the ring was full under [`Overload::DropOldest`]), so the
    /// caller can account for them. Under [`Overload::Block`] waits for
    /// room; returns `item` itself when every receiver is gone.
    pub fn push(&self, item: T) -> Vec<T> {
        self.counters.pushed.fetch_add(1, Ordering::Relaxed);
        let mut dropped = Vec::new();
        let mut item = item;
        loop {
            match self.policy {
                Overload::DropOldest => match self.tx.try_send(item) {
                    Ok(()) => return dropped,
                    Err(TrySendError::Full(back)) => {
                        item = back;
                        if let Ok(old) = self.rx.try_recv() {
                            self.counters.dropped.fetch_add(1, Ordering::Relaxed);
                            dropped.push(old);
                        }
                    }
                    Err(TrySendError::Disconnected(back)) => {
                        dropped.push(back);
                        return dropped;
                    }
                },
                Overload::Block => {
                    // Cannot fail: the producer holds a receiver itself.
                    let _ = self.tx.send(item);
                    return dropped;
                }
            }
        }
    }

    /// A receiver for a worker.
    pub fn receiver(&self) -> Receiver<T> {
        self.rx.clone()
    }

    /// Items queued now.
    pub fn depth(&self) -> usize {
        self.tx.len()
    }

    /// Largest number of items the ring holds.
    pub fn capacity(&self) -> usize {
        self.tx.capacity().unwrap_or(0)
    }

    /// The overload policy.
    pub fn policy(&self) -> Overload {
        self.policy
    }

    /// The counters (shareable with status reporting).
    pub fn counters(&self) -> Arc<RingCounters> {
        self.counters.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_ring_drops_the_oldest_and_keeps_the_newest() {
        let r = ring(3, Overload::DropOldest);
        for i in 0..3 {
            assert!(r.push(i).is_empty());
        }
        assert_eq!(r.push(3), vec![0], "the oldest goes");
        assert_eq!(r.push(4), vec![1]);
        assert_eq!(r.depth(), 3, "never more than the capacity");
        let rx = r.receiver();
        let left: Vec<i32> = rx.try_iter().collect();
        assert_eq!(left, vec![2, 3, 4]);
        assert_eq!(r.counters().dropped(), 2);
        assert_eq!(r.counters().pushed(), 5);
    }

    #[test]
    fn overload_never_blocks_the_producer_and_memory_stays_bounded() {
        let r = ring(8, Overload::DropOldest);
        for i in 0..10_000 {
            r.push(vec![i as u8; 16]);
            assert!(r.depth() <= 8);
        }
        assert_eq!(r.counters().dropped(), 10_000 - 8);
    }

    #[test]
    fn closing_the_producer_lets_workers_drain_then_stop() {
        let r = ring(4, Overload::Block);
        let rx = r.receiver();
        let worker = std::thread::spawn(move || rx.iter().sum::<u64>());
        for i in 1..=100u64 {
            assert!(r.push(i).is_empty(), "blocking ring loses nothing");
        }
        drop(r);
        assert_eq!(worker.join().unwrap(), 5050);
    }
}
