//! A persistent thread pool for the step: workers live as long as the backend, a job is
//! handed over by bumping an epoch (no spawn, no allocation per step), and the caller
//! is worker 0. Waiting spins briefly, then yields, then parks, so that a short step
//! costs well under a microsecond of hand-over while an idle pool costs no CPU.
//! [`Barrier`] separates the steps of a multi-step job inside one hand-over.

use std::cell::UnsafeCell;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering::*};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long a waiter spins before it yields, and an idle worker yields before it
/// parks: long enough to bridge the driver's work between two `step` calls, short
/// enough not to burn a core that someone else could use.
const SPIN: Duration = Duration::from_micros(50);
const IDLE: Duration = Duration::from_millis(2);

type Job = &'static (dyn Fn(usize) + Sync);

struct Shared {
    epoch: AtomicU64,
    job: UnsafeCell<Option<Job>>,
    done: AtomicUsize,
    panicked: AtomicBool,
    quit: AtomicBool,
    sleepers: AtomicUsize,
    lock: Mutex<()>,
    wake: Condvar,
}

// SAFETY: `job` is written only by the owner while no worker reads it (before the
// epoch bump, after all workers reported done).
unsafe impl Sync for Shared {}

/// Persistent workers; [`Pool::run`] calls a closure once per worker index.
pub struct Pool {
    threads: usize,
    shared: Arc<Shared>,
    handles: Vec<JoinHandle<()>>,
}

impl Pool {
    /// A pool of `threads` workers in all (the caller counts as one; 0 means one per
    /// available core).
    pub fn new(threads: usize) -> Pool {
        let threads = if threads == 0 {
            std::thread::available_parallelism().map_or(1, |n| n.get())
        } else {
            threads
        };
        let shared = Arc::new(Shared {
            epoch: AtomicU64::new(0),
            job: UnsafeCell::new(None),
            done: AtomicUsize::new(0),
            panicked: AtomicBool::new(false),
            quit: AtomicBool::new(false),
            sleepers: AtomicUsize::new(0),
            lock: Mutex::new(()),
            wake: Condvar::new(),
        });
        let handles = (1..threads)
            .map(|id| {
                let sh = shared.clone();
                std::thread::Builder::new()
                    .name(format!("capflow-cpu-{id}"))
                    .spawn(move || worker(&sh, id))
                    .expect("spawn worker thread")
            })
            .collect();
        Pool {
            threads,
            shared,
            handles,
        }
    }

    /// Number of workers, the caller included.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Run `f(id)` for every id in `0..threads` (id 0 on the calling thread) and wait
    /// for all. Panics if any worker panicked.
    pub fn run(&self, f: &(dyn Fn(usize) + Sync)) {
        if self.threads == 1 {
            f(0);
            return;
        }
        let sh = &*self.shared;
        // SAFETY: the reference outlives the job: we return only after every worker
        // reported done, and workers never keep it past that.
        let job: Job = unsafe { std::mem::transmute::<&(dyn Fn(usize) + Sync), Job>(f) };
        unsafe { *sh.job.get() = Some(job) };
        sh.done.store(0, Relaxed);
        sh.epoch.fetch_add(1, SeqCst);
        if sh.sleepers.load(SeqCst) > 0 {
            let _g = sh.lock.lock().unwrap();
            sh.wake.notify_all();
        }
        let mine = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(0)));
        let want = self.threads - 1;
        let mut w = Backoff::new();
        while sh.done.load(Acquire) < want {
            w.snooze();
        }
        unsafe { *sh.job.get() = None };
        if let Err(e) = mine {
            std::panic::resume_unwind(e);
        }
        if sh.panicked.swap(false, Relaxed) {
            panic!("a CPU backend worker thread panicked");
        }
    }
}

/// Spin, then yield: for short waits between threads that are both running.
pub struct Backoff {
    k: u32,
    since: Option<Instant>,
}

impl Default for Backoff {
    fn default() -> Self {
        Self::new()
    }
}

impl Backoff {
    /// A fresh wait.
    pub fn new() -> Self {
        Backoff { k: 0, since: None }
    }
    /// Time spent waiting so far (coarse: read every 64 calls).
    fn waited(&self) -> Duration {
        self.since.map_or(Duration::ZERO, |t| t.elapsed())
    }
    /// One round of waiting: spin for the first 50 us, then yield.
    #[inline]
    pub fn snooze(&mut self) {
        self.k = self.k.wrapping_add(1);
        if !self.k.is_multiple_of(64) {
            std::hint::spin_loop();
            return;
        }
        let t = *self.since.get_or_insert_with(Instant::now);
        if t.elapsed() < SPIN {
            std::hint::spin_loop();
        } else {
            std::thread::yield_now();
        }
    }
}

fn worker(sh: &Shared, id: usize) {
    let mut seen = 0u64;
    loop {
        let mut w = Backoff::new();
        loop {
            let e = sh.epoch.load(Acquire);
            if e != seen {
                seen = e;
                break;
            }
            if sh.quit.load(Relaxed) {
                return;
            }
            if w.waited() < IDLE {
                w.snooze();
            } else {
                let mut g = sh.lock.lock().unwrap();
                sh.sleepers.fetch_add(1, SeqCst);
                while sh.epoch.load(SeqCst) == seen && !sh.quit.load(SeqCst) {
                    g = sh.wake.wait(g).unwrap();
                }
                sh.sleepers.fetch_sub(1, SeqCst);
                w = Backoff::new();
            }
        }
        if sh.quit.load(Relaxed) {
            return;
        }
        // SAFETY: set before the epoch bump we just observed (Acquire).
        let job = unsafe { (*sh.job.get()).expect("job set") };
        if std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| job(id))).is_err() {
            sh.panicked.store(true, Relaxed);
        }
        sh.done.fetch_add(1, Release);
    }
}

impl Drop for Pool {
    fn drop(&mut self) {
        self.shared.quit.store(true, SeqCst);
        {
            let _g = self.shared.lock.lock().unwrap();
            self.shared.wake.notify_all();
        }
        for h in self.handles.drain(..) {
            let _ = h.join();
        }
    }
}

/// A spinning barrier for the workers of one job (between the steps of `step(n)`).
pub struct Barrier {
    n: usize,
    count: AtomicUsize,
    generation: AtomicUsize,
}

impl Barrier {
    /// A barrier for `n` participants.
    pub fn new(n: usize) -> Barrier {
        Barrier {
            n,
            count: AtomicUsize::new(0),
            generation: AtomicUsize::new(0),
        }
    }

    /// Wait until all `n` participants arrived; all writes before the barrier are
    /// visible to everyone after it.
    #[cfg(test)]
    pub fn wait(&self) {
        if self.n == 1 {
            return;
        }
        let g = self.generation.load(Acquire);
        if self.count.fetch_add(1, AcqRel) + 1 == self.n {
            self.count.store(0, Relaxed);
            self.generation.fetch_add(1, Release);
        } else {
            let mut w = Backoff::new();
            while self.generation.load(Acquire) == g {
                w.snooze();
            }
        }
    }

    /// [`Barrier::wait`] that gives up when `poison` is raised (a participant
    /// panicked and will never arrive); false then, and the barrier is not reusable.
    pub fn wait_unless(&self, poison: &AtomicBool) -> bool {
        if self.n == 1 {
            return true;
        }
        let g = self.generation.load(Acquire);
        if self.count.fetch_add(1, AcqRel) + 1 == self.n {
            self.count.store(0, Relaxed);
            self.generation.fetch_add(1, Release);
        } else {
            let mut w = Backoff::new();
            while self.generation.load(Acquire) == g {
                if poison.load(Relaxed) {
                    return false;
                }
                w.snooze();
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_worker_runs_once_per_job_and_barrier_orders() {
        let pool = Pool::new(3);
        let hits = AtomicUsize::new(0);
        for _ in 0..1000 {
            pool.run(&|id| {
                hits.fetch_add(id + 1, Relaxed);
            });
        }
        assert_eq!(hits.load(Relaxed), 1000 * 6);
        // a panic on a worker reaches the caller, and the pool stays usable
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            pool.run(&|id| {
                if id == 2 {
                    panic!("worker 2 fails on purpose");
                }
            })
        }));
        assert!(r.is_err(), "worker panic was swallowed");
        pool.run(&|id| {
            hits.fetch_add(id, Relaxed);
        });
        assert_eq!(hits.load(Relaxed), 1000 * 6 + 3);
        let b = Barrier::new(3);
        let v: Vec<AtomicUsize> = (0..3).map(|_| AtomicUsize::new(0)).collect();
        pool.run(&|id| {
            for s in 0..100 {
                v[id].store(s + 1, Relaxed);
                b.wait();
                for w in &v {
                    assert!(w.load(Relaxed) > s);
                }
                b.wait();
            }
        });
    }
}
