//! An iterator run ahead on a thread of its own, its items handed over in batches: ingest
//! reads, hashes and decodes a lone recording there while it assembles and writes the messages
//! before (docs/decisions.md §4).

use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

/// Items per batch handed over: the cost of a hand-over spread over many messages.
const BATCH_ITEMS: usize = 1024;
/// Weight ([`Weigh`]) after which a batch is handed over early (large messages).
const BATCH_BYTES: usize = 4 << 20;
/// Batches waiting to be taken. With the one being filled and the one being taken, memory
/// holds at most four batches, 4 × [`BATCH_BYTES`] beyond one item each.
const QUEUED: usize = 2;

/// The bytes an item holds, for bounding a batch.
pub(crate) trait Weigh {
    /// Bytes held, roughly.
    fn weight(&self) -> usize;
}

/// The items of an iterator, computed on a thread of its own: the same items, in the same
/// order. Dropping it stops the thread; a panic of the thread is resumed where the items are
/// taken, so a thread that broke never reads as an iterator that ended.
pub(crate) struct Ahead<T> {
    batches: Option<Receiver<Vec<T>>>,
    current: std::vec::IntoIter<T>,
    thread: Option<JoinHandle<()>>,
}

impl<T: Weigh + Send + 'static> Ahead<T> {
    /// Starts running `items` on a thread of its own; `Err(items)` when the system gives no
    /// thread (an address-space or thread limit), for the caller to run them where it is.
    pub(crate) fn new<I: Iterator<Item = T> + Send + 'static>(items: I) -> Result<Ahead<T>, I> {
        let (sender, batches) = sync_channel(QUEUED);
        // The items are handed over once the thread is there, so that they stay the caller's
        // when it is not.
        let (hand, handed) = sync_channel::<I>(1);
        let spawned = std::thread::Builder::new().spawn(move || {
            if let Ok(items) = handed.recv() {
                fill(items, &sender);
            }
        });
        let Ok(thread) = spawned else {
            return Err(items);
        };
        hand.send(items).map_err(|unsent| unsent.0)?;
        Ok(Ahead {
            batches: Some(batches),
            current: Vec::new().into_iter(),
            thread: Some(thread),
        })
    }
}

/// The thread: `items` in batches, until they end or the receiver is gone.
fn fill<T: Weigh>(items: impl Iterator<Item = T>, sender: &SyncSender<Vec<T>>) {
    let mut batch = Vec::with_capacity(BATCH_ITEMS);
    let mut bytes = 0usize;
    for item in items {
        bytes += item.weight();
        batch.push(item);
        if batch.len() == BATCH_ITEMS || bytes >= BATCH_BYTES {
            let full = std::mem::replace(&mut batch, Vec::with_capacity(BATCH_ITEMS));
            bytes = 0;
            if sender.send(full).is_err() {
                return;
            }
        }
    }
    if !batch.is_empty() {
        let _ = sender.send(batch);
    }
}

impl<T> Iterator for Ahead<T> {
    type Item = T;

    fn next(&mut self) -> Option<T> {
        loop {
            if let Some(item) = self.current.next() {
                return Some(item);
            }
            let batch = self.batches.as_ref()?.recv();
            match batch {
                Ok(batch) => self.current = batch.into_iter(),
                Err(_) => {
                    // The thread has ended: at the end of the items, or at a panic.
                    self.batches = None;
                    if let Some(Err(panic)) = self.thread.take().map(JoinHandle::join) {
                        std::panic::resume_unwind(panic);
                    }
                    return None;
                }
            }
        }
    }
}

impl<T> Drop for Ahead<T> {
    fn drop(&mut self) {
        // The receiver goes first: a thread blocked on a full queue then stops.
        self.batches = None;
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Item(usize);

    fn started<I: Iterator<Item = Item> + Send + 'static>(items: I) -> Ahead<Item> {
        Ahead::new(items).ok().expect("a thread")
    }

    impl Weigh for Item {
        fn weight(&self) -> usize {
            self.0
        }
    }

    #[test]
    fn the_items_come_in_order_whatever_their_batches() {
        // Light items (batches of BATCH_ITEMS), heavy ones (a batch each), and a mix.
        let weights: [fn(usize) -> usize; 3] = [
            |_| 1,
            |_| BATCH_BYTES,
            |i| if i % 7 == 0 { BATCH_BYTES / 3 } else { 8 },
        ];
        for weight in weights {
            let n = 3 * BATCH_ITEMS + 5;
            let got: Vec<usize> = started((0..n).map(move |i| Item(weight(i))))
                .enumerate()
                .map(|(i, item)| {
                    assert_eq!(item.0, weight(i));
                    i
                })
                .collect();
            assert_eq!(got.len(), n);
        }
        assert_eq!(started(std::iter::empty::<Item>()).count(), 0);
    }

    #[test]
    fn dropping_it_stops_an_endless_thread() {
        let mut ahead = started((0..).map(Item));
        assert_eq!(ahead.next().map(|i| i.0), Some(0));
        drop(ahead); // joins: the test would hang if the thread went on
    }

    #[test]
    fn a_panic_of_the_thread_is_not_an_end() {
        let items = (0..2 * BATCH_ITEMS).map(|i| {
            assert!(i < BATCH_ITEMS + 3, "the source broke");
            Item(1)
        });
        let taken =
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| started(items).count()));
        assert!(
            taken.is_err(),
            "a broken source must not read as one that ended"
        );
    }
}
