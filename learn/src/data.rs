//! A corpus as the learner sees it ([`Frames`]: normalized features per receiver, positions,
//! flights and split, built from plain arrays) and its mini-batches: SSL batches of temporally
//! contiguous segments ([`SslSampler`], stage I) and labelled (features, position) batches pooled
//! over corpora and receivers ([`LabelledPool`], stage II). Seeded: batch k of a sampler is drawn
//! from its own random stream (seed, k) ([`step_rng`]), so a resumed run needs only the step to
//! continue with the same batches.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tch::{Kind, Tensor};

use crate::error::{LearnError, Result};
use crate::normalizer::CoordNormalizer;
use crate::ssl::SslBatch;

/// One receiver's raw features and the statistics that normalize them.
#[derive(Debug, Clone, Copy)]
pub struct ReceiverFeatures<'a> {
    /// Features of every snapshot, [N, d] row-major.
    pub raw: &'a [f32],
    /// Per-feature mean, [d].
    pub mean: &'a [f32],
    /// Per-feature standard deviation, [d] (> 0).
    pub std: &'a [f32],
}

/// One corpus, ready for learning: features of each receiver normalized as `(h - mean) / std`
/// (optionally followed by the receiver's identity code, [`Frames::with_receiver_codes`]),
/// positions (m), each snapshot's flight, index within its flight and split.
#[derive(Debug)]
pub struct Frames {
    /// Normalized features per receiver, each [N, d] float32 (d counts the identity code).
    features: Vec<Tensor>,
    /// Length of the identity code at the end of each feature row (0: none).
    codes: usize,
    /// UAV positions, [N, 3] float32, metres.
    positions: Tensor,
    /// Flight index per snapshot.
    pub flights: Vec<i32>,
    /// Snapshot index within its flight.
    pub frame: Vec<i64>,
    /// Training-split mask.
    pub train: Vec<bool>,
}

impl Frames {
    /// The frames of `receivers` (each [N, d]) with positions [N] (m), flights [N] and split [N];
    /// consecutive snapshots of one flight are consecutive in time.
    pub fn new(
        receivers: &[ReceiverFeatures<'_>],
        feature_len: usize,
        positions: &[[f64; 3]],
        flights: Vec<i32>,
        train: Vec<bool>,
    ) -> Result<Self> {
        let n = flights.len();
        let bad = |what: &'static str, found: usize, expected: usize| LearnError::Shape {
            what,
            expected: format!("[{expected}]"),
            found: vec![found as i64],
        };
        if receivers.is_empty() {
            return Err(LearnError::Batch("a corpus needs at least one receiver"));
        }
        for r in receivers {
            if r.raw.len() != n * feature_len {
                return Err(bad("receiver features", r.raw.len(), n * feature_len));
            }
            if r.mean.len() != feature_len || r.std.len() != feature_len {
                return Err(bad("feature statistics", r.mean.len().min(r.std.len()), feature_len));
            }
        }
        if positions.len() != n || train.len() != n {
            return Err(bad("positions and split", positions.len().min(train.len()), n));
        }
        let features = receivers
            .iter()
            .map(|r| {
                let raw = Tensor::from_slice(r.raw).view([n as i64, feature_len as i64]);
                ((raw - Tensor::from_slice(r.mean)) / Tensor::from_slice(r.std)).to_kind(Kind::Float)
            })
            .collect();
        let flat: Vec<f32> = positions.iter().flatten().map(|&v| v as f32).collect();
        let mut frame = Vec::with_capacity(n);
        for (i, flight) in flights.iter().enumerate() {
            frame.push(if i > 0 && flights[i - 1] == *flight { frame[i - 1] + 1 } else { 0 });
        }
        Ok(Self { features, codes: 0, positions: Tensor::from_slice(&flat).view([n as i64, 3]), flights, frame, train })
    }

    /// Appends to every row of receiver m the one-hot code e_m of length M (the number of
    /// receivers): a model that shares its weights over receivers then knows which one it
    /// sees, since the same tap is a different ellipsoid at each (its first layer learns one
    /// embedding per receiver). Corpora that a model shares must list their receivers in the
    /// same order.
    pub fn with_receiver_codes(mut self) -> Self {
        let m = self.receivers() as i64;
        for (r, features) in self.features.iter_mut().enumerate() {
            let n = features.size()[0];
            let code = Tensor::eye(m, (Kind::Float, features.device())).narrow(0, r as i64, 1);
            *features = Tensor::cat(&[&*features, &code.expand([n, m], false)], 1).contiguous();
        }
        self.codes += m as usize;
        self
    }

    /// Number of snapshots N.
    pub fn snapshots(&self) -> usize {
        self.flights.len()
    }

    /// Number of receivers M.
    pub fn receivers(&self) -> usize {
        self.features.len()
    }

    /// Feature length d (the model's input, identity code included).
    pub fn feature_len(&self) -> usize {
        self.features[0].size()[1] as usize
    }

    /// Length of the front end's part of each feature row (d without the identity code).
    pub fn front_end_len(&self) -> usize {
        self.feature_len() - self.codes
    }

    /// Indices of the snapshots outside the training split.
    pub fn test_indices(&self) -> Vec<usize> {
        (0..self.snapshots()).filter(|&i| !self.train[i]).collect()
    }

    /// Receiver `m`'s normalized features at the snapshots `indices`, [len, d].
    pub(crate) fn features_at(&self, m: usize, indices: &[usize]) -> Tensor {
        rows(&self.features[m], indices)
    }

    /// Receiver `m`'s normalized features of every snapshot [N, d] and the positions [N, 3] (m),
    /// without a copy.
    pub(crate) fn receiver(&self, m: usize) -> (&Tensor, &Tensor) {
        (&self.features[m], &self.positions)
    }

    /// Positions at the snapshots `indices`, [len, 3] float32 metres.
    pub(crate) fn positions_at(&self, indices: &[usize]) -> Tensor {
        rows(&self.positions, indices)
    }

    /// Per-receiver inputs of a prediction at `indices`: receiver m's features where
    /// `taking_part(m)`, `None` for the others.
    pub(crate) fn views_at(&self, indices: &[usize], taking_part: impl Fn(usize) -> bool) -> Vec<Option<Tensor>> {
        (0..self.receivers()).map(|m| taking_part(m).then(|| self.features_at(m, indices))).collect()
    }
}

/// Rows `indices` of `t` (along axis 0).
pub(crate) fn rows(t: &Tensor, indices: &[usize]) -> Tensor {
    let idx: Vec<i64> = indices.iter().map(|&i| i as i64).collect();
    t.index_select(0, &Tensor::from_slice(&idx))
}

/// The random stream of batch `step` (1-based) of a sampler seeded with `seed`: ChaCha8 keyed by
/// `seed`, stream `step`; independent of every other batch.
pub fn step_rng(seed: u64, step: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(step);
    rng
}

/// Contiguous training snapshots of one flight: corpus index, first snapshot, length.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Stretch {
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
    corpora: Vec<&'a Frames>,
    stretches: Vec<Stretch>,
    segments: usize,
    segment_len: usize,
    seed: u64,
    /// Batches drawn so far by the iterator.
    drawn: u64,
}

impl<'a> SslSampler<'a> {
    /// A sampler over the training frames of `corpora`; `None` when no flight has a training
    /// stretch of at least `segment_len` frames.
    pub fn new(corpora: Vec<&'a Frames>, segments: usize, segment_len: usize, seed: u64) -> Option<Self> {
        let mut stretches = Vec::new();
        for (c, corpus) in corpora.iter().enumerate() {
            let mut i = 0;
            while i < corpus.snapshots() {
                let start = i;
                while i < corpus.snapshots() && corpus.train[i] && corpus.flights[i] == corpus.flights[start] {
                    i += 1;
                }
                if i - start >= segment_len {
                    stretches.push(Stretch { corpus: c, start, len: i - start });
                }
                i = i.max(start + 1);
            }
        }
        (!stretches.is_empty()).then_some(Self { corpora, stretches, segments, segment_len, seed, drawn: 0 })
    }

    /// The segments of batch `step` (1-based).
    pub fn segments(&self, step: u64) -> Vec<Segment> {
        let mut rng = step_rng(self.seed, step);
        (0..self.segments)
            .map(|_| {
                let stretch = self.stretches[rng.random_range(0..self.stretches.len())];
                let receiver = rng.random_range(0..self.corpora[stretch.corpus].receivers());
                let start = stretch.start + rng.random_range(0..=stretch.len - self.segment_len);
                Segment { corpus: stretch.corpus, receiver, start, len: self.segment_len }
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

/// A labelled mini-batch: features h [B, d] and positions x0 [B, 3] (m).
#[derive(Debug)]
pub struct LabelledBatch {
    /// Features, [B, d].
    pub(crate) features: Tensor,
    /// Positions, [B, 3] metres.
    pub(crate) positions: Tensor,
}

/// Labelled pairs pooled over corpora and receivers, drawn in random batches with replacement.
#[derive(Debug)]
pub struct LabelledPool {
    all: LabelledBatch,
    batch_size: usize,
    seed: u64,
    /// Batches drawn so far by the iterator.
    drawn: u64,
}

impl LabelledPool {
    /// The pairs (h_m[i], x[i]) for every receiver m of each corpus and its `labelled` indices.
    pub fn new(parts: &[(&Frames, &[usize])], batch_size: usize, seed: u64) -> Self {
        let mut features = Vec::new();
        let mut positions = Vec::new();
        for (corpus, labelled) in parts {
            for m in 0..corpus.receivers() {
                features.push(corpus.features_at(m, labelled));
                positions.push(corpus.positions_at(labelled));
            }
        }
        let all = LabelledBatch { features: Tensor::cat(&features, 0), positions: Tensor::cat(&positions, 0) };
        Self { all, batch_size, seed, drawn: 0 }
    }

    /// The coordinate normalizer fitted on every labelled position of the pool.
    pub fn normalizer(&self) -> Result<CoordNormalizer> {
        CoordNormalizer::fit(&self.all.positions)
    }

    /// Every pair of the pool as one batch (for fits over the whole labelled set).
    pub fn everything(&self) -> &LabelledBatch {
        &self.all
    }

    /// Batch `step` (1-based): `batch_size` pairs drawn with replacement.
    pub fn batch(&self, step: u64) -> LabelledBatch {
        let pool = self.all.features.size()[0];
        let mut rng = step_rng(self.seed, step);
        let idx: Vec<i64> = (0..self.batch_size).map(|_| rng.random_range(0..pool)).collect();
        let idx = Tensor::from_slice(&idx).to_kind(Kind::Int64);
        LabelledBatch {
            features: self.all.features.index_select(0, &idx),
            positions: self.all.positions.index_select(0, &idx),
        }
    }
}

impl Iterator for LabelledPool {
    type Item = LabelledBatch;

    fn next(&mut self) -> Option<LabelledBatch> {
        self.drawn += 1;
        Some(self.batch(self.drawn))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frames(n: usize, flights: Vec<i32>, train: Vec<bool>) -> Frames {
        let raw: Vec<f32> = (0..n * 2).map(|v| v as f32).collect();
        let (mean, std) = ([1.0f32, 2.0], [2.0f32, 4.0]);
        let positions: Vec<[f64; 3]> = (0..n).map(|i| [i as f64, 0.0, 10.0]).collect();
        let r = ReceiverFeatures { raw: &raw, mean: &mean, std: &std };
        Frames::new(&[r, r], 2, &positions, flights, train).unwrap()
    }

    #[test]
    fn frames_normalize_and_count_snapshots_within_flights() {
        let f = frames(4, vec![0, 0, 1, 1], vec![true, false, true, true]);
        assert_eq!(f.frame, [0, 1, 0, 1]);
        assert_eq!(f.test_indices(), [1]);
        let row: Vec<f32> = Vec::try_from(f.features_at(1, &[3]).flatten(0, -1)).unwrap();
        assert_eq!(row, [(6.0 - 1.0) / 2.0, (7.0 - 2.0) / 4.0]);
        let raw = [0.0f32; 3];
        let short = ReceiverFeatures { raw: &raw, mean: &[0.0, 0.0], std: &[1.0, 1.0] };
        assert!(matches!(
            Frames::new(&[short], 2, &[[0.0; 3]; 2], vec![0, 0], vec![true; 2]),
            Err(LearnError::Shape { .. })
        ));
    }

    #[test]
    fn receiver_codes_follow_the_features_one_hot() {
        let f = frames(3, vec![0, 0, 0], vec![true; 3]).with_receiver_codes();
        assert_eq!((f.feature_len(), f.front_end_len()), (4, 2));
        for m in 0..2 {
            let row: Vec<f32> = Vec::try_from(f.features_at(m, &[2]).flatten(0, -1)).unwrap();
            let code: Vec<f32> = (0..2).map(|r| if r == m { 1.0 } else { 0.0 }).collect();
            assert_eq!(row, [[(4.0 - 1.0) / 2.0, (5.0 - 2.0) / 4.0].as_slice(), &code].concat(), "receiver {m}");
        }
    }

    #[test]
    fn segments_stay_inside_one_flights_training_stretch_and_batches_repeat_by_step() {
        let flights: Vec<i32> = (0..40).map(|i| i / 20).collect();
        let train: Vec<bool> = (0..40).map(|i| (2..18).contains(&(i % 20))).collect();
        let f = frames(40, flights.clone(), train.clone());
        let sampler = SslSampler::new(vec![&f], 4, 5, 9).unwrap();
        for step in 1..20 {
            for s in sampler.segments(step) {
                let idx = s.start..s.start + s.len;
                assert!(idx.clone().all(|i| train[i] && flights[i] == flights[s.start]), "{s:?}");
            }
        }
        assert_eq!(sampler.segments(3), sampler.segments(3));
        assert!(SslSampler::new(vec![&f], 4, 17, 9).is_none(), "no stretch of 17 training frames");
        let pool = LabelledPool::new(&[(&f, &[2, 3, 4][..])], 8, 1);
        let (a, b) = (pool.batch(2), pool.batch(2));
        assert_eq!(a.positions.size(), [8, 3]);
        assert!(a.positions.equal(&b.positions) && a.features.equal(&b.features));
        assert_eq!(pool.everything().features.size(), [6, 2], "3 labels x 2 receivers");
    }
}
