//! Running a scenario to its end and feeding every sample to the writers.
//!
//! The simulation and the writers run on two threads: the simulation fills batches of samples
//! and hands them over a bounded channel to a writer thread, which formats and writes them and
//! sends the emptied batches back for reuse. The two cores of a gateway-class machine then share
//! the work, and no sample is allocated anew after start-up.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;

use crate::output::{OutputError, RunWriter};
use crate::record::Sample;
use crate::scenario::Scenario;
use crate::sim::{SimError, Simulation};
use crate::summary::RunSummary;

/// Samples per batch handed to the writer thread; progress and cancellation are checked once a
/// batch.
const BATCH_SAMPLES: usize = 1000;
/// Batches in flight between the threads.
const BATCHES_IN_FLIGHT: usize = 4;

/// Why a run did not complete.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The simulation could not start.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// A writer failed.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// The run was cancelled (Ctrl-C).
    #[error("interrupted at {at_s:.2} s of simulated time")]
    Interrupted {
        /// Simulated time reached [s].
        at_s: f64,
    },
    /// The writer thread panicked (a bug).
    #[error("the writer thread stopped unexpectedly")]
    WriterPanicked,
}

/// A batch of samples; only the first `len` are valid, the rest are kept for their allocations.
struct Batch {
    samples: Vec<Sample>,
    len: usize,
}

/// Runs `scenario` to its end, hands every sample to each of `writers` (in order, on a second
/// thread), calls `progress(done, total)` after every batch and stops with
/// [`RunError::Interrupted`] as soon as `cancel` is set.
pub fn run_scenario(
    scenario: &Scenario,
    writers: &mut [&mut (dyn RunWriter + Send)],
    cancel: &AtomicBool,
    mut progress: impl FnMut(u64, u64),
) -> Result<RunSummary, RunError> {
    let mut sim = Simulation::new(scenario)?;
    let total = sim.total_samples();
    let mut summary = RunSummary::new(scenario);
    let (full_tx, full_rx) = mpsc::sync_channel::<Batch>(BATCHES_IN_FLIGHT);
    let (empty_tx, empty_rx) = mpsc::channel::<Batch>();

    std::thread::scope(|scope| {
        let writer = scope.spawn(move || -> Result<(), OutputError> {
            for batch in full_rx {
                for sample in batch.samples.iter().take(batch.len) {
                    for writer in writers.iter_mut() {
                        writer.write_sample(sample)?;
                    }
                }
                // The producer may have finished already; then the batch is simply dropped.
                empty_tx.send(batch).ok();
            }
            Ok(())
        });

        let mut batch = Batch {
            samples: Vec::with_capacity(BATCH_SAMPLES),
            len: 0,
        };
        let mut outcome = Ok(());
        while let Some(sample) = sim.next_sample() {
            summary.add(sample, scenario.sample_time_s);
            match batch.samples.get_mut(batch.len) {
                Some(slot) => slot.clone_from(sample),
                None => batch.samples.push(sample.clone()),
            }
            batch.len += 1;
            let done = sample.index + 1;
            if batch.len == BATCH_SAMPLES || done == total {
                let next = empty_rx.try_recv().unwrap_or_else(|_| Batch {
                    samples: Vec::with_capacity(BATCH_SAMPLES),
                    len: 0,
                });
                if full_tx.send(std::mem::replace(&mut batch, next)).is_err() {
                    // The writer stopped on an error; it is reported below.
                    break;
                }
                batch.len = 0;
                if cancel.load(Ordering::Relaxed) {
                    outcome = Err(RunError::Interrupted {
                        at_s: done as f64 * scenario.sample_time_s,
                    });
                    break;
                }
                progress(done, total);
            }
        }
        drop(full_tx);
        let written = writer.join().map_err(|_| RunError::WriterPanicked)?;
        written?;
        outcome
    })?;
    progress(total, total);
    Ok(summary)
}
