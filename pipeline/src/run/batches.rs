//! Mini-batches of a run: SSL batches of temporally contiguous segments (stage I) and labelled
//! (features, position) batches pooled over corpora and receivers (stage II). Seeded: batch k of
//! a sampler is drawn from its own random stream (seed, k) ([`step_rng`]), so a resumed run
//! needs only the step to continue with the same batches.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skysense_learn::SslBatch;
use tch::{Kind, Tensor};

use super::corpus::{rows, Corpus};

/// The random stream of batch `step` (1-based) of a sampler seeded with `seed`: ChaCha8 keyed by
/// `seed`, stream `step`; independent of every other batch.
pub fn step_rng(seed: u64, step: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(step);
    rng
}

/// Contiguous snapshots of one flight: corpus index, first snapshot, length.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Run {
    corpus: usize,
    start: usize,
    len: usize,
}

/// One SSL segment: which corpus and receiver, and the snapshots `start..start + len`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Segment {
    /// Index into the sampler's corpora.
    pub corpus: usize,
    /// Receiver index.
    pub receiver: usize,
    /// First snapshot (index into the corpus).
    pub start: usize,
    /// Number of snapshots.
    pub len: usize,
}

/// Draws SSL batches: `segments` segments of `segment_len` consecutive training frames, each
/// from a random flight, receiver and offset; segment ids tell the loss which pairs may match.
#[derive(Debug)]
pub struct SslSampler<'a> {
    corpora: Vec<&'a Corpus>,
    runs: Vec<Run>,
    segments: usize,
    segment_len: usize,
    seed: u64,
    /// Batches drawn so far by the iterator.
    drawn: u64,
}

impl<'a> SslSampler<'a> {
    /// A sampler over the training frames of `corpora`; `None` when no flight has a training
    /// run of at least `segment_len` frames.
    pub fn new(corpora: Vec<&'a Corpus>, segments: usize, segment_len: usize, seed: u64) -> Option<Self> {
        let mut runs = Vec::new();
        for (c, corpus) in corpora.iter().enumerate() {
            let mut i = 0;
            while i < corpus.snapshots() {
                let start = i;
                while i < corpus.snapshots() && corpus.train[i] && corpus.flights[i] == corpus.flights[start] {
                    i += 1;
                }
                if i - start >= segment_len {
                    runs.push(Run { corpus: c, start, len: i - start });
                }
                i = i.max(start + 1);
            }
        }
        (!runs.is_empty()).then_some(Self { corpora, runs, segments, segment_len, seed, drawn: 0 })
    }

    /// The segments of batch `step` (1-based).
    pub fn segments(&self, step: u64) -> Vec<Segment> {
        let mut rng = step_rng(self.seed, step);
        (0..self.segments)
            .map(|_| {
                let run = self.runs[rng.random_range(0..self.runs.len())];
                let receiver = rng.random_range(0..self.corpora[run.corpus].features.len());
                let start = run.start + rng.random_range(0..=run.len - self.segment_len);
                Segment { corpus: run.corpus, receiver, start, len: self.segment_len }
            })
            .collect()
    }

    /// Batch `step` (1-based).
    pub fn batch(&self, step: u64) -> SslBatch {
        let segments = self.segments(step);
        let mut features = Vec::with_capacity(segments.len());
        let mut segment = Vec::with_capacity(segments.len() * self.segment_len);
        let mut time = Vec::with_capacity(segments.len() * self.segment_len);
        for (s, seg) in segments.iter().enumerate() {
            let corpus = self.corpora[seg.corpus];
            features.push(corpus.features[seg.receiver].narrow(0, seg.start as i64, seg.len as i64));
            segment.extend(std::iter::repeat_n(s as i64, seg.len));
            time.extend(corpus.frame[seg.start..seg.start + seg.len].iter().copied());
        }
        SslBatch {
            features: Tensor::cat(&features, 0),
            segment: Tensor::from_slice(&segment),
            time: Tensor::from_slice(&time),
        }
    }
}

impl Iterator for SslSampler<'_> {
    type Item = SslBatch;

    fn next(&mut self) -> Option<SslBatch> {
        self.drawn += 1;
        Some(self.batch(self.drawn))
    }
}

/// Labelled pairs pooled over corpora and receivers, drawn in random batches with replacement.
#[derive(Debug)]
pub struct LabelledPool {
    features: Tensor,
    positions: Tensor,
    batch_size: usize,
    seed: u64,
    /// Batches drawn so far by the iterator.
    drawn: u64,
}

impl LabelledPool {
    /// The pairs (h_m[i], x[i]) for every receiver m of each corpus and its `labelled` indices.
    pub fn new(parts: &[(&Corpus, &[usize])], batch_size: usize, seed: u64) -> Self {
        let mut features = Vec::new();
        let mut positions = Vec::new();
        for (corpus, labelled) in parts {
            for h in &corpus.features {
                features.push(rows(h, labelled));
                positions.push(rows(&corpus.positions, labelled));
            }
        }
        Self { features: Tensor::cat(&features, 0), positions: Tensor::cat(&positions, 0), batch_size, seed, drawn: 0 }
    }

    /// All labelled positions, [P, 3] metres (for the coordinate normalizer).
    pub fn positions(&self) -> &Tensor {
        &self.positions
    }

    /// All labelled features, [P, d].
    pub fn features(&self) -> &Tensor {
        &self.features
    }

    /// Batch `step` (1-based): h [B, d], x0 [B, 3] metres, B rows drawn with replacement.
    pub fn batch(&self, step: u64) -> (Tensor, Tensor) {
        let pool = self.features.size()[0];
        let mut rng = step_rng(self.seed, step);
        let idx: Vec<i64> = (0..self.batch_size).map(|_| rng.random_range(0..pool)).collect();
        let idx = Tensor::from_slice(&idx).to_kind(Kind::Int64);
        (self.features.index_select(0, &idx), self.positions.index_select(0, &idx))
    }
}

impl Iterator for LabelledPool {
    type Item = (Tensor, Tensor);

    fn next(&mut self) -> Option<(Tensor, Tensor)> {
        self.drawn += 1;
        Some(self.batch(self.drawn))
    }
}
