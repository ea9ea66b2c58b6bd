//! A one-way queue between two threads whose receiver spins (yielding the core to anything
//! else that is runnable) before it sleeps. On small virtual machines a thread that sleeps
//! and is woken costs far more than the hand-off itself: an idle virtual CPU halts, and waking
//! it goes through the host, so a run whose controller thread slept on every step would spend
//! most of its time waking up (docs/benchmarks.md has the figures).

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Condvar, Mutex};
use std::time::{Duration, Instant};

/// How long a receiver spins before it sleeps: longer than one EnergyPlus step, one DQN
/// gradient step and one lock-step round of the swarm, so no side of a step-by-step exchange
/// sleeps in a steady run. The swarm's nodes wait for their next event this long too.
pub const SPIN: Duration = Duration::from_millis(2);

/// One turn of a waiting spin: a few pause instructions, then the core is yielded, so another
/// runnable thread (a second run on the same cores) gets it and an idle core stays awake for
/// the value that is about to come. The pauses make an in-process run faster than a bare
/// yield loop (fewer system calls, likely) and leave the swarm's lock-step round as it was.
pub fn spin_turn() {
    for _ in 0..16 {
        std::hint::spin_loop();
    }
    std::thread::yield_now();
}

/// A queue with one sender and one receiver; either side may close it.
pub struct Handoff<T> {
    queue: Mutex<VecDeque<T>>,
    ready: Condvar,
    waiting: AtomicBool,
    closed: AtomicBool,
}

impl<T> Default for Handoff<T> {
    fn default() -> Self {
        Handoff {
            queue: Mutex::new(VecDeque::new()),
            ready: Condvar::new(),
            waiting: AtomicBool::new(false),
            closed: AtomicBool::new(false),
        }
    }
}

impl<T> Handoff<T> {
    fn lock(&self) -> std::sync::MutexGuard<'_, VecDeque<T>> {
        self.queue
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// Queues `value`; gives it back when the queue is closed.
    pub fn send(&self, value: T) -> Result<(), T> {
        if self.closed.load(Ordering::Acquire) {
            return Err(value);
        }
        self.lock().push_back(value);
        if self.waiting.load(Ordering::Acquire) {
            self.ready.notify_one();
        }
        Ok(())
    }

    /// The next value, or `None` once the queue is closed and empty.
    pub fn recv(&self) -> Option<T> {
        let start = Instant::now();
        loop {
            if let Some(value) = self.lock().pop_front() {
                return Some(value);
            }
            if self.closed.load(Ordering::Acquire) || start.elapsed() > SPIN {
                break;
            }
            spin_turn();
        }
        let mut queue = self.lock();
        loop {
            if let Some(value) = queue.pop_front() {
                self.waiting.store(false, Ordering::Release);
                return Some(value);
            }
            if self.closed.load(Ordering::Acquire) {
                self.waiting.store(false, Ordering::Release);
                return None;
            }
            self.waiting.store(true, Ordering::Release);
            // A bounded wait: a notification sent between our check and the wait is never lost
            // for long, since the sender pushes under the same lock we hold until wait().
            queue = self
                .ready
                .wait_timeout(queue, Duration::from_millis(50))
                .unwrap_or_else(|poisoned| poisoned.into_inner())
                .0;
        }
    }

    /// Takes a value if one is queued.
    pub fn try_recv(&self) -> Option<T> {
        self.lock().pop_front()
    }

    /// Closes the queue: sends fail, and a receiver gets what is left, then `None`.
    pub fn close(&self) {
        self.closed.store(true, Ordering::Release);
        let _guard = self.lock();
        self.ready.notify_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    #[test]
    fn values_cross_in_order_and_closing_ends_the_receiver() {
        let q = Arc::new(Handoff::default());
        let sender = {
            let q = q.clone();
            std::thread::spawn(move || {
                for i in 0..1000 {
                    q.send(i).unwrap();
                }
                q.close();
            })
        };
        let received: Vec<i32> = std::iter::from_fn(|| q.recv()).collect();
        sender.join().unwrap();
        assert_eq!(received, (0..1000).collect::<Vec<_>>());
        assert_eq!(q.send(5), Err(5), "a closed queue refuses values");
    }

    #[test]
    fn a_sleeping_receiver_wakes_on_send() {
        let q = Arc::new(Handoff::default());
        let receiver = {
            let q = q.clone();
            std::thread::spawn(move || q.recv())
        };
        std::thread::sleep(Duration::from_millis(20)); // past the spin: it sleeps
        q.send("hello").unwrap();
        assert_eq!(receiver.join().unwrap(), Some("hello"));
    }
}
