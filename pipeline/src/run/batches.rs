//! Mini-batches of a run: SSL batches of temporally contiguous segments (stage I) and labelled
//! (features, position) batches pooled over corpora and receivers (stage II). Seeded.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skysense_learn::SslBatch;
use tch::{Kind, Tensor};

use super::corpus::{rows, Corpus};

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
    rng: ChaCha8Rng,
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
        (!runs.is_empty()).then(|| Self { corpora, runs, segments, segment_len, rng: ChaCha8Rng::seed_from_u64(seed) })
    }

    /// The segments of the next batch.
    pub fn segments(&mut self) -> Vec<Segment> {
        (0..self.segments)
            .map(|_| {
                let run = self.runs[self.rng.random_range(0..self.runs.len())];
                let receiver = self.rng.random_range(0..self.corpora[run.corpus].features.len());
                let start = run.start + self.rng.random_range(0..=run.len - self.segment_len);
                Segment { corpus: run.corpus, receiver, start, len: self.segment_len }
            })
            .collect()
    }

    /// The next batch.
    pub fn batch(&mut self) -> SslBatch {
        let segments = self.segments();
        let mut features = Vec::with_capacity(segments.len());
        let mut segment = Vec::with_capacity(segments.len() * self.segment_len);
        let mut time = Vec::with_capacity(segments.len() * self.segment_len);
        for (s, seg) in segments.iter().enumerate() {
            let corpus = self.corpora[seg.corpus];
            features.push(corpus.features[seg.receiver].narrow(0, seg.start as i64, seg.len as i64));
            segment.extend(std::iter::repeat_n(s as i64, seg.len));
            time.extend(corpus.frame[seg.start..seg.start + seg.len].iter().copied());
        }
        SslBatch { features: Tensor::cat(&features, 0), segment: Tensor::from_slice(&segment), time: Tensor::from_slice(&time) }
    }
}

impl Iterator for SslSampler<'_> {
    type Item = SslBatch;

    fn next(&mut self) -> Option<SslBatch> {
        Some(self.batch())
    }
}

/// Labelled pairs pooled over corpora and receivers, drawn in random batches with replacement.
#[derive(Debug)]
pub struct LabelledPool {
    features: Tensor,
    positions: Tensor,
    batch_size: usize,
    rng: ChaCha8Rng,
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
        Self {
            features: Tensor::cat(&features, 0),
            positions: Tensor::cat(&positions, 0),
            batch_size,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// All labelled positions, [P, 3] metres (for the coordinate normalizer).
    pub fn positions(&self) -> &Tensor {
        &self.positions
    }

    /// All labelled features, [P, d].
    pub fn features(&self) -> &Tensor {
        &self.features
    }

    /// The next batch (h [B, d], x0 [B, 3] metres).
    pub fn batch(&mut self) -> (Tensor, Tensor) {
        let pool = self.features.size()[0];
        let idx: Vec<i64> = (0..self.batch_size).map(|_| self.rng.random_range(0..pool)).collect();
        let idx = Tensor::from_slice(&idx).to_kind(Kind::Int64);
        (self.features.index_select(0, &idx), self.positions.index_select(0, &idx))
    }
}

impl Iterator for LabelledPool {
    type Item = (Tensor, Tensor);

    fn next(&mut self) -> Option<(Tensor, Tensor)> {
        Some(self.batch())
    }
}
