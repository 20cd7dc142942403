//! Checkpoints and frames written on threads of their own: the driver's thread reads
//! the state or the fields back (the only part that needs the backend) and the
//! encoding and writing run beside the next steps, so an output holds the queue no
//! longer than its readback. One checkpoint and one frame at a time: the next one,
//! any other use of the sink, and the end of the run wait for the one in flight, and
//! a failed write's error is kept, to be reported once the run's other files are
//! written.

use super::checkpoint::Checkpoint;
use super::Sink;
use crate::domain::Fields;
use crate::output::{OutputError, VtkEncoding};
use std::path::PathBuf;
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Instant;

/// A write in flight on its thread, or done here (no thread could be started).
enum Pending {
    Thread(JoinHandle<Result<f64, OutputError>>),
    Done(Result<f64, OutputError>),
}

/// The checkpoint write in flight, if any, and the seconds of its readback.
#[derive(Default)]
pub(super) struct CheckpointWriter {
    in_flight: Option<(Pending, f64)>,
}

impl CheckpointWriter {
    /// Wait for the write in flight, if any: the seconds of its readback and write,
    /// or why it failed.
    pub fn wait(&mut self) -> Option<Result<f64, OutputError>> {
        let (pending, read_s) = self.in_flight.take()?;
        let done = match pending {
            Pending::Thread(h) => h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)),
            Pending::Done(d) => d,
        };
        Some(done.map(|write_s| read_s + write_s))
    }

    /// Wait for the write in flight (its outcome is returned), then start writing
    /// `ck` into `dir` (`read_s`: the seconds its readback took). Where no thread can
    /// be started, `ck` is written here; its outcome comes with the next wait.
    pub fn start(
        &mut self,
        ck: Checkpoint,
        dir: PathBuf,
        read_s: f64,
    ) -> Option<Result<f64, OutputError>> {
        let before = self.wait();
        let ck = Arc::new(ck);
        let write = |ck: &Checkpoint, dir: &std::path::Path| {
            let t = Instant::now();
            ck.write(dir).map(|()| t.elapsed().as_secs_f64())
        };
        let spawned = {
            let (ck, dir) = (ck.clone(), dir.clone());
            std::thread::Builder::new()
                .name("capflow-checkpoint".into())
                .spawn(move || write(&ck, &dir))
        };
        let pending = match spawned {
            Ok(h) => Pending::Thread(h),
            Err(_) => Pending::Done(write(&ck, &dir)),
        };
        self.in_flight = Some((pending, read_s));
        before
    }
}

/// A frame being written on its thread: the sink comes back with the outcome.
type FrameJob = JoinHandle<(Sink, Result<(), OutputError>)>;

/// The run's [`Sink`], whose frames are written on a thread beside the next steps
/// (one at a time): every other use of the sink waits for the frame in flight, and
/// the first failed frame's error is kept for the end of the run.
pub(super) struct Frames {
    sink: Option<Sink>,
    in_flight: Option<FrameJob>,
    failed: Option<OutputError>,
}

impl Frames {
    /// Frames written through `sink`.
    pub fn new(sink: Sink) -> Self {
        Frames {
            sink: Some(sink),
            in_flight: None,
            failed: None,
        }
    }

    /// The sink, once the frame in flight is written.
    pub fn sink(&mut self) -> &mut Sink {
        if let Some(h) = self.in_flight.take() {
            let (sink, done) = h.join().unwrap_or_else(|p| std::panic::resume_unwind(p));
            self.sink = Some(sink);
            if let Err(e) = done {
                self.failed.get_or_insert(e);
            }
        }
        self.sink.as_mut().expect("the sink is back")
    }

    /// Start writing frame `step` (time `t`) of `fields` with the capsules'
    /// `outlines`, and with `capsules_in` (the run's folder) their outlines as
    /// `fields/capsules_NNNN.vtp` too, numbered as the frame. Where no thread can be
    /// started, the frame is written here.
    pub fn frame(
        &mut self,
        step: u64,
        t: f64,
        fields: Arc<Fields>,
        outlines: Vec<Vec<[f64; 2]>>,
        capsules_in: Option<PathBuf>,
    ) {
        self.sink();
        let mut sink = self.sink.take().expect("the sink is back");
        let frame = FrameArgs {
            step,
            t,
            fields,
            outlines,
            capsules_in,
        };
        // (the sink goes to the thread once it runs, so that it stays here if none can)
        let (tx, rx) = std::sync::mpsc::channel::<(Sink, FrameArgs)>();
        let spawned = std::thread::Builder::new()
            .name("capflow-frame".into())
            .spawn(move || {
                let (mut sink, frame) = rx.recv().expect("the sink comes");
                let done = frame.write(&mut sink);
                (sink, done)
            });
        match spawned {
            Ok(h) => {
                tx.send((sink, frame)).expect("the frame thread waits");
                self.in_flight = Some(h);
            }
            Err(_) => {
                if let Err(e) = frame.write(&mut sink) {
                    self.failed.get_or_insert(e);
                }
                self.sink = Some(sink);
            }
        }
    }

    /// The first failed frame's error, once every frame is written.
    pub fn failed(&mut self) -> Option<OutputError> {
        self.sink();
        self.failed.take()
    }
}

/// What [`Frames::frame`] writes.
struct FrameArgs {
    step: u64,
    t: f64,
    fields: Arc<Fields>,
    outlines: Vec<Vec<[f64; 2]>>,
    capsules_in: Option<PathBuf>,
}

impl FrameArgs {
    fn write(&self, sink: &mut Sink) -> Result<(), OutputError> {
        let k = sink.frame(self.step, self.t, &self.fields, &self.outlines)?;
        let Some(dir) = &self.capsules_in else {
            return Ok(());
        };
        let path = dir.join(format!("fields/capsules_{k:04}.vtp"));
        crate::output::write_vtp(&path, &self.outlines, Some(self.t), VtkEncoding::Binary)
    }
}
