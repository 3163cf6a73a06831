//! Periodic progress lines on stderr during training.

use std::time::Instant;

/// Prints `[skysense-learn] <label> step k/K loss L (R steps/s)` every `every` steps, R
/// measured over the steps since the previous line.
#[derive(Debug)]
pub(crate) struct Progress {
    label: String,
    every: u64,
    total: u64,
    since: Instant,
    since_step: u64,
}

impl Progress {
    pub fn new(label: impl Into<String>, every: u64, start_step: u64, total: u64) -> Self {
        Self { label: label.into(), every, total, since: Instant::now(), since_step: start_step }
    }

    /// Records that step `step` (1-based, global) finished with `loss`.
    pub fn tick(&mut self, step: u64, loss: f64) {
        if self.every == 0 || !step.is_multiple_of(self.every) {
            return;
        }
        let dt = self.since.elapsed().as_secs_f64().max(1e-9);
        let rate = (step - self.since_step) as f64 / dt;
        eprintln!("[skysense-learn] {} step {step}/{} loss {loss:.5} ({rate:.1} steps/s)", self.label, self.total);
        self.since = Instant::now();
        self.since_step = step;
    }

    /// Runs `step` on each of `batches`, ticking after each with the global step count and
    /// loss it returns; the last loss, `None` if no step ran.
    pub fn run<B>(
        &mut self,
        batches: impl IntoIterator<Item = B>,
        mut step: impl FnMut(B) -> crate::Result<(u64, f64)>,
    ) -> crate::Result<Option<f64>> {
        let mut last = None;
        for batch in batches {
            let (global, loss) = step(batch)?;
            self.tick(global, loss);
            last = Some(loss);
        }
        Ok(last)
    }
}
