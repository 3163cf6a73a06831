//! A corpus as the learner sees it ([`Frames`]: normalized features per receiver, positions,
//! flights and split, built from plain arrays, and the views a model takes of each snapshot) and
//! its mini-batches: SSL batches of temporally contiguous segments ([`SslSampler`], stage I) and
//! labelled (features, position) batches pooled over corpora and views ([`LabelledPool`], stage
//! II), optionally augmented ([`Augmentation`]). Seeded: batch k of a sampler is drawn from its
//! own random stream (seed, k) ([`step_rng`]), so a resumed run needs only the step to continue
//! with the same batches.
//!
//! A model sees a snapshot either distributed, one view per receiver (the paper's per-station
//! posteriors, fused afterwards), or centralized ([`Frames::centralized`]): one view holding
//! every receiver's features side by side, [h_0 | h_1 | .. | h_{M-1} | p], where p [M] flags the
//! receivers present and an absent receiver's block is zero. The block's place tells the model
//! which receiver it is, so it can intersect the receivers' range ellipsoids itself.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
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
    /// Length of the codes (identity, domain) at the end of each feature row (0: none).
    codes: usize,
    /// Whether a model sees all receivers at once ([`Frames::centralized`]).
    centralized: bool,
    /// UAV positions, [N, 3] float32, metres.
    positions: Tensor,
    /// The origin each snapshot's position is learned from, [N, 3] float32, metres (zero
    /// unless [`Frames::with_origins`]).
    origins: Tensor,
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
        Ok(Self {
            features,
            codes: 0,
            centralized: false,
            positions: Tensor::from_slice(&flat).view([n as i64, 3]),
            origins: Tensor::zeros([n as i64, 3], (Kind::Float, tch::Device::Cpu)),
            flights,
            frame,
            train,
        })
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

    /// Appends to every row of every receiver one column holding `domain` (0 for a simulated
    /// corpus, 1 for the target, by the run's convention): a model trained on several corpora at
    /// once can then learn what differs between them instead of averaging it away. Like the
    /// identity code, it is left alone by [`Augmentation`].
    pub fn with_domain_code(self, domain: f32) -> Self {
        let (n, device) = (self.snapshots() as i64, self.positions.device());
        self.with_columns(Tensor::full([n, 1], f64::from(domain), (Kind::Float, device)))
    }

    /// Appends to every receiver's row of snapshot i the `width` values
    /// `condition[i * width..(i + 1) * width]` ([N, width] row-major, of order one): what is
    /// known of the snapshot from outside one receiver's CSI, the same for every view (the
    /// physics localizer's estimate from all receivers, in a run). Like the identity code, it is
    /// left alone by [`Augmentation`]'s noise; a dropped receiver's copy goes with its block.
    pub fn with_snapshot_condition(self, condition: &[f32], width: usize) -> Result<Self> {
        let n = self.snapshots();
        if width == 0 || condition.len() != n * width {
            let expected = format!("[{}] ({n} snapshots x width {width} > 0)", n * width);
            return Err(LearnError::Shape {
                what: "snapshot condition",
                expected,
                found: vec![condition.len() as i64],
            });
        }
        let columns = Tensor::from_slice(condition).view([n as i64, width as i64]).to_device(self.positions.device());
        Ok(self.with_columns(columns))
    }

    /// The frames with each snapshot's position learned from the origin `origins_m[i]` (m, one
    /// per snapshot; the physics tracker's estimate, in a run): the labelled pairs hold
    /// `x - origin` ([`LabelledPool`]), and a trained method adds the origin back to what it
    /// predicts ([`crate::Inputs`]), so that a model that has learned nothing falls back on the
    /// origin instead of the mean position, and learns the origin's error instead of the place.
    pub fn with_origins(mut self, origins_m: &[[f64; 3]]) -> Result<Self> {
        let n = self.snapshots();
        if origins_m.len() != n {
            let expected = format!("[{n}, 3]");
            return Err(LearnError::Shape { what: "origins", expected, found: vec![origins_m.len() as i64, 3] });
        }
        let flat: Vec<f32> = origins_m.iter().flatten().map(|&v| v as f32).collect();
        self.origins = Tensor::from_slice(&flat).view([n as i64, 3]).to_device(self.positions.device());
        Ok(self)
    }

    /// Appends `columns` [N, c] to every receiver's rows, as codes (after the front end's part).
    fn with_columns(mut self, columns: Tensor) -> Self {
        for features in &mut self.features {
            *features = Tensor::cat(&[&*features, &columns], 1).contiguous();
        }
        self.codes += columns.size()[1] as usize;
        self
    }

    /// The centralized layout: one view per snapshot with every receiver's features side by
    /// side and the receivers' presence flags (see the module docs). The place of a block is the
    /// receiver's identity, so identity codes ([`Frames::with_receiver_codes`]) are not needed.
    pub fn centralized(mut self) -> Self {
        self.centralized = true;
        self
    }

    /// Number of views a model takes of one snapshot: M distributed, 1 centralized.
    pub fn views(&self) -> usize {
        if self.centralized {
            1
        } else {
            self.receivers()
        }
    }

    /// Number of snapshots N.
    pub fn snapshots(&self) -> usize {
        self.flights.len()
    }

    /// Number of receivers M.
    pub fn receivers(&self) -> usize {
        self.features.len()
    }

    /// Length of one view, the model's input: a receiver's row d (identity code included)
    /// distributed, M d + M centralized.
    pub fn feature_len(&self) -> usize {
        if self.centralized {
            self.receivers() * (self.receiver_len() + 1)
        } else {
            self.receiver_len()
        }
    }

    /// Length d of one receiver's row (identity code included).
    fn receiver_len(&self) -> usize {
        self.features[0].size()[1] as usize
    }

    /// Length of the front end's part of each receiver's row (d without the codes).
    pub fn front_end_len(&self) -> usize {
        self.receiver_len() - self.codes
    }

    /// Where the noise of an [`Augmentation`] goes and what its receiver dropout removes.
    fn row_layout(&self) -> RowLayout {
        RowLayout {
            centralized: self.centralized,
            receivers: self.receivers(),
            receiver_len: self.receiver_len(),
            front_end_len: self.front_end_len(),
        }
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

    /// The origins of the snapshots `indices` ([`Frames::with_origins`]), [len, 3] float32 metres.
    pub(crate) fn origins_at(&self, indices: &[usize]) -> Tensor {
        rows(&self.origins, indices)
    }

    /// The views of a prediction at `indices` with the receivers `taking_part`: distributed,
    /// receiver m's features where `taking_part(m)` and `None` for the others; centralized, the
    /// one view [len, M d + M] with the absent receivers' blocks and flags zero (`None` when
    /// no receiver takes part).
    pub(crate) fn views_at(&self, indices: &[usize], taking_part: impl Fn(usize) -> bool) -> Vec<Option<Tensor>> {
        if !self.centralized {
            return (0..self.receivers()).map(|m| taking_part(m).then(|| self.features_at(m, indices))).collect();
        }
        let present: Vec<bool> = (0..self.receivers()).map(taking_part).collect();
        if !present.contains(&true) {
            return vec![None];
        }
        let len = indices.len() as i64;
        let mut blocks: Vec<Tensor> = present
            .iter()
            .enumerate()
            .map(|(m, &p)| {
                if p {
                    self.features_at(m, indices)
                } else {
                    Tensor::zeros([len, self.receiver_len() as i64], (Kind::Float, self.positions.device()))
                }
            })
            .collect();
        let flags: Vec<f32> = present.iter().map(|&p| if p { 1.0 } else { 0.0 }).collect();
        blocks.push(Tensor::from_slice(&flags).view([1, -1]).expand([len, flags.len() as i64], false));
        vec![Some(Tensor::cat(&blocks, 1))]
    }

    /// View `v` of every snapshot `indices` with all receivers present, [len, feature_len].
    fn view_at(&self, v: usize, indices: &[usize]) -> Tensor {
        if self.centralized {
            self.views_at(indices, |_| true).remove(0).expect("every receiver takes part")
        } else {
            self.features_at(v, indices)
        }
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

/// One SSL segment: which corpus and view, and the snapshots `start..start + len`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Segment {
    /// Index into the sampler's corpora.
    pub corpus: usize,
    /// View index (the receiver, distributed; 0, centralized).
    pub view: usize,
    /// First snapshot (index into the corpus).
    pub start: usize,
    /// Number of snapshots.
    pub len: usize,
}

/// Draws SSL batches: `segments` segments of `segment_len` consecutive training frames, each
/// from a random flight, view and offset; segment ids tell the loss which pairs may match.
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
                let view = rng.random_range(0..self.corpora[stretch.corpus].views());
                let start = stretch.start + rng.random_range(0..=stretch.len - self.segment_len);
                Segment { corpus: stretch.corpus, view, start, len: self.segment_len }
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
            let indices: Vec<usize> = (seg.start..seg.start + seg.len).collect();
            features.push(corpus.view_at(seg.view, &indices));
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

/// What stage II's labelled batches do to their features, on the normalized scale (features
/// have standard deviation 1): the regularization that keeps a model from learning each
/// training flight's features by heart.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Augmentation {
    /// Standard deviation of the Gaussian noise added to every front-end feature (normalized
    /// units; identity codes and presence flags are left alone).
    pub feature_noise: f64,
    /// Centralized layout: the chance that each receiver of a row is removed (its block and flag
    /// zeroed; at least one receiver stays), so that the model survives a missing receiver.
    pub receiver_dropout: f64,
}

impl Augmentation {
    /// Checks noise >= 0 and dropout in [0, 1).
    pub fn validate(&self) -> Result<()> {
        if !(self.feature_noise >= 0.0) {
            let value = self.feature_noise.to_string();
            return Err(LearnError::Config { field: "train.feature_noise", value, expected: ">= 0" });
        }
        if !(0.0..1.0).contains(&self.receiver_dropout) {
            let value = self.receiver_dropout.to_string();
            return Err(LearnError::Config { field: "train.receiver_dropout", value, expected: "in [0, 1)" });
        }
        Ok(())
    }

    fn is_none(&self) -> bool {
        self.feature_noise == 0.0 && self.receiver_dropout == 0.0
    }
}

/// The columns of a view's row, for [`Augmentation`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct RowLayout {
    centralized: bool,
    receivers: usize,
    /// Length of one receiver's block (identity code included).
    receiver_len: usize,
    /// Its front-end part (the first columns of the block).
    front_end_len: usize,
}

impl RowLayout {
    /// Per row and column, 1 where the front end's features are (noise goes there), [cols].
    fn front_end_mask(&self) -> Vec<f32> {
        let block: Vec<f32> = (0..self.receiver_len).map(|c| if c < self.front_end_len { 1.0 } else { 0.0 }).collect();
        if !self.centralized {
            return block;
        }
        let mut mask: Vec<f32> = block.iter().copied().cycle().take(self.receivers * self.receiver_len).collect();
        mask.extend(std::iter::repeat_n(0.0, self.receivers));
        mask
    }

    /// The multiplier [cols] that removes the receivers `dropped` from a centralized row.
    fn keep_mask(&self, dropped: &[bool]) -> Vec<f32> {
        let keep = |m: usize| if dropped[m] { 0.0 } else { 1.0 };
        let mut mask: Vec<f32> =
            (0..self.receivers).flat_map(|m| std::iter::repeat_n(keep(m), self.receiver_len)).collect();
        mask.extend((0..self.receivers).map(keep));
        mask
    }
}

/// Labelled pairs pooled over corpora and views, drawn in random batches with replacement and
/// augmented ([`Augmentation`]); optionally a mixture of two pools ([`LabelledPool::mixed_with`]).
#[derive(Debug)]
pub struct LabelledPool {
    all: LabelledBatch,
    batch_size: usize,
    seed: u64,
    augmentation: Augmentation,
    layout: Option<RowLayout>,
    /// Mixed pools: the first row of the second pool in `all` and the chance that a batch row
    /// comes from it.
    mix: Option<(i64, f64)>,
    /// Batches drawn so far by the iterator.
    drawn: u64,
}

impl LabelledPool {
    /// The pairs (v[i], x[i]) for every view v of each corpus and its `labelled` indices (every
    /// receiver alone, distributed; all receivers together, centralized). The corpora share
    /// their layout.
    pub fn new(parts: &[(&Frames, &[usize])], batch_size: usize, seed: u64) -> Self {
        let mut features = Vec::new();
        let mut positions = Vec::new();
        for (corpus, labelled) in parts {
            for v in 0..corpus.views() {
                features.push(corpus.view_at(v, labelled));
                positions.push(corpus.positions_at(labelled) - corpus.origins_at(labelled));
            }
        }
        let all = LabelledBatch { features: Tensor::cat(&features, 0), positions: Tensor::cat(&positions, 0) };
        let layout = parts.first().map(|(c, _)| c.row_layout());
        Self { all, batch_size, seed, augmentation: Augmentation::default(), layout, mix: None, drawn: 0 }
    }

    /// This pool and `other` (same layout) as one: each row of a batch comes from `other` with
    /// probability `share` (in [0, 1]), from this pool otherwise, so that a small pool can be
    /// trained on with a larger one beside it (the target's few labels with the simulated
    /// corpora). [`LabelledPool::everything`] then holds both.
    pub fn mixed_with(mut self, other: LabelledPool, share: f64) -> Self {
        let first = self.all.features.size()[0];
        let share = match (first, other.all.features.size()[0]) {
            (_, 0) => return self,
            (0, _) => 1.0,
            _ => share,
        };
        self.all = LabelledBatch {
            features: Tensor::cat(&[&self.all.features, &other.all.features], 0),
            positions: Tensor::cat(&[&self.all.positions, &other.all.positions], 0),
        };
        self.mix = Some((first, share));
        self
    }

    /// The same pool with its batches augmented by `augmentation` (assumed validated).
    pub fn augmented(mut self, augmentation: Augmentation) -> Self {
        self.augmentation = augmentation;
        self
    }

    /// The coordinate normalizer fitted on every labelled position of the pool.
    pub fn normalizer(&self) -> Result<CoordNormalizer> {
        CoordNormalizer::fit(&self.all.positions)
    }

    /// Every pair of the pool as one batch, never augmented (for fits over the whole labelled
    /// set).
    pub fn everything(&self) -> &LabelledBatch {
        &self.all
    }

    /// Batch `step` (1-based): `batch_size` pairs drawn with replacement, augmented.
    pub fn batch(&self, step: u64) -> LabelledBatch {
        let pool = self.all.features.size()[0];
        let mut rng = step_rng(self.seed, step);
        let idx: Vec<i64> = match self.mix {
            None => (0..self.batch_size).map(|_| rng.random_range(0..pool)).collect(),
            Some((first, share)) => (0..self.batch_size)
                .map(
                    |_| if rng.random_bool(share) { rng.random_range(first..pool) } else { rng.random_range(0..first) },
                )
                .collect(),
        };
        let idx = Tensor::from_slice(&idx).to_kind(Kind::Int64);
        let features = self.all.features.index_select(0, &idx);
        let features = match self.layout {
            Some(layout) if !self.augmentation.is_none() => self.augment(features, layout, &mut rng),
            _ => features,
        };
        LabelledBatch { features, positions: self.all.positions.index_select(0, &idx) }
    }

    /// `features` [B, cols] with the augmentation's noise and receiver dropout, from `rng`.
    fn augment(&self, features: Tensor, layout: RowLayout, rng: &mut ChaCha8Rng) -> Tensor {
        let (rows, cols) = (features.size()[0], features.size()[1]);
        let Augmentation { feature_noise, receiver_dropout } = self.augmentation;
        let mut out = features;
        if feature_noise > 0.0 {
            let noise: Vec<f32> =
                (0..rows * cols).map(|_| rng.sample::<f32, _>(StandardNormal) * feature_noise as f32).collect();
            let mask = Tensor::from_slice(&layout.front_end_mask()).view([1, cols]);
            out += Tensor::from_slice(&noise).view([rows, cols]) * mask;
        }
        if layout.centralized && receiver_dropout > 0.0 {
            let mut keep = Vec::with_capacity((rows * cols) as usize);
            for _ in 0..rows {
                let mut dropped: Vec<bool> = (0..layout.receivers).map(|_| rng.random_bool(receiver_dropout)).collect();
                if dropped.iter().all(|&d| d) {
                    dropped[rng.random_range(0..layout.receivers)] = false;
                }
                keep.extend(layout.keep_mask(&dropped));
            }
            out *= Tensor::from_slice(&keep).view([rows, cols]);
        }
        out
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
    fn the_centralized_view_puts_receivers_side_by_side_with_their_flags() {
        let f = frames(3, vec![0, 0, 0], vec![true; 3]).centralized();
        assert_eq!((f.views(), f.feature_len(), f.front_end_len()), (1, 6, 2));
        let views = f.views_at(&[2], |m| m == 1);
        assert_eq!(views.len(), 1);
        let row: Vec<f32> = Vec::try_from(views[0].as_ref().unwrap().flatten(0, -1)).unwrap();
        assert_eq!(row, [0.0, 0.0, (4.0 - 1.0) / 2.0, (5.0 - 2.0) / 4.0, 0.0, 1.0], "receiver 0 absent");
        assert!(f.views_at(&[0], |_| false)[0].is_none());
        let pool = LabelledPool::new(&[(&f, &[0, 1][..])], 4, 1);
        assert_eq!(pool.everything().features.size(), [2, 6], "one row per labelled snapshot");
    }

    #[test]
    fn augmentation_noises_the_front_end_and_drops_receivers_but_never_all() {
        let n = 400;
        let f = frames(n, vec![0; n], vec![true; n]).centralized();
        let all: Vec<usize> = (0..n).collect();
        let pool = LabelledPool::new(&[(&f, &all)], 4000, 3);
        let plain = pool.batch(1).features;
        let noise = Augmentation { feature_noise: 0.5, receiver_dropout: 0.0 };
        let noisy = LabelledPool::new(&[(&f, &all)], 4000, 3).augmented(noise).batch(1).features;
        let diff = &noisy - &plain;
        let std = diff.narrow(1, 0, 4).std(true).double_value(&[]);
        assert!((std - 0.5).abs() < 0.02, "noise std {std}");
        assert_eq!(diff.narrow(1, 4, 2).abs().max().double_value(&[]), 0.0, "flags untouched");
        let drop = Augmentation { feature_noise: 0.0, receiver_dropout: 0.4 };
        let dropped = LabelledPool::new(&[(&f, &all)], 4000, 3).augmented(drop);
        let a = dropped.batch(2).features;
        assert!(a.equal(&dropped.batch(2).features), "seeded by the step");
        let flags = a.narrow(1, 4, 2);
        let present = flags.sum_dim_intlist(1, false, None);
        assert!(present.min().double_value(&[]) >= 1.0, "a row kept no receiver");
        // P(dropped) = 0.4, with the all-dropped rows (0.16) giving one receiver back: 0.32.
        let gone = 1.0 - flags.mean(Kind::Float).double_value(&[]);
        assert!((gone - 0.32).abs() < 0.03, "dropped share {gone}");
        // A dropped receiver's block is zero, a kept one's unchanged.
        let block0 = a.narrow(1, 0, 2).abs().sum_dim_intlist(1, false, None);
        let gone0 = flags.select(1, 0).eq(0.0);
        assert_eq!(block0.masked_select(&gone0).sum(Kind::Float).double_value(&[]), 0.0);
        assert!(Augmentation { feature_noise: -1.0, receiver_dropout: 0.0 }.validate().is_err());
        assert!(Augmentation { feature_noise: 0.0, receiver_dropout: 1.0 }.validate().is_err());
    }

    #[test]
    fn the_domain_code_ends_every_row_and_is_left_alone_by_the_noise() {
        let n = 50;
        let f = frames(n, vec![0; n], vec![true; n]).with_receiver_codes().with_domain_code(1.0);
        assert_eq!((f.feature_len(), f.front_end_len()), (5, 2));
        let row: Vec<f32> = Vec::try_from(f.features_at(1, &[0]).flatten(0, -1)).unwrap();
        assert_eq!(row[2..], [0.0, 1.0, 1.0], "identity code e_1, then the domain");
        let all: Vec<usize> = (0..n).collect();
        let noise = Augmentation { feature_noise: 0.5, receiver_dropout: 0.0 };
        let noisy = LabelledPool::new(&[(&f, &all)], 200, 3).augmented(noise).batch(1).features;
        assert!(noisy.narrow(1, 4, 1).eq(1.0).all().int64_value(&[]) == 1, "the domain column is untouched");
        let centralized = frames(n, vec![0; n], vec![true; n]).with_domain_code(0.0).centralized();
        assert_eq!(centralized.feature_len(), 2 * 3 + 2, "each receiver's block carries the code");
    }

    #[test]
    fn the_snapshot_condition_ends_every_receivers_row_and_survives_the_noise() {
        let n = 30;
        let condition: Vec<f32> = (0..n * 2).map(|v| v as f32 / 10.0).collect();
        let f =
            frames(n, vec![0; n], vec![true; n]).with_receiver_codes().with_snapshot_condition(&condition, 2).unwrap();
        assert_eq!((f.feature_len(), f.front_end_len()), (6, 2));
        for m in 0..2 {
            let row: Vec<f32> = Vec::try_from(f.features_at(m, &[7]).flatten(0, -1)).unwrap();
            assert_eq!(row[4..], [1.4, 1.5], "receiver {m}: snapshot 7's values after the identity code");
        }
        let all: Vec<usize> = (0..n).collect();
        let noise = Augmentation { feature_noise: 0.5, receiver_dropout: 0.0 };
        let pool = LabelledPool::new(&[(&f, &all)], 100, 3);
        let (plain, noisy) =
            (pool.batch(1).features, LabelledPool::new(&[(&f, &all)], 100, 3).augmented(noise).batch(1).features);
        assert!(plain.narrow(1, 2, 4).equal(&noisy.narrow(1, 2, 4)), "codes and condition untouched");
        let centralized =
            frames(n, vec![0; n], vec![true; n]).with_snapshot_condition(&condition, 2).unwrap().centralized();
        let row: Vec<f32> =
            Vec::try_from(centralized.views_at(&[3], |m| m == 0)[0].as_ref().unwrap().flatten(0, -1)).unwrap();
        assert_eq!(row[2..4], [0.6, 0.7], "the present receiver's block carries it");
        assert_eq!(row[4..8], [0.0; 4], "the absent one's block is zero");
        for (values, width) in [(&condition[1..], 2), (&condition[..], 0), (&condition[..], 3)] {
            let bad = frames(n, vec![0; n], vec![true; n]).with_snapshot_condition(values, width);
            assert!(matches!(bad, Err(LearnError::Shape { what: "snapshot condition", .. })), "width {width}");
        }
    }

    #[test]
    fn labelled_pairs_hold_the_position_from_its_origin() {
        let n = 4;
        let origins: Vec<[f64; 3]> = (0..n).map(|i| [1.0, -2.0, i as f64]).collect();
        let f = frames(n, vec![0; n], vec![true; n]).with_origins(&origins).unwrap();
        let pool = LabelledPool::new(&[(&f, &[1, 3][..])], 4, 1);
        let labels: Vec<f32> = Vec::try_from(pool.everything().positions.flatten(0, -1)).unwrap();
        // Positions are (i, 0, 10); two receivers, each with both snapshots.
        let expected = [[0.0, 2.0, 9.0], [2.0, 2.0, 7.0]].concat();
        assert_eq!(labels, [expected.clone(), expected].concat());
        assert!(matches!(
            frames(n, vec![0; n], vec![true; n]).with_origins(&origins[1..]),
            Err(LearnError::Shape { what: "origins", .. })
        ));
    }

    #[test]
    fn a_mixed_pool_draws_each_row_from_the_second_pool_with_its_share() {
        let n = 40;
        let f = frames(n, vec![0; n], vec![true; n]);
        let (few, many): (Vec<usize>, Vec<usize>) = ((0..4).collect(), (10..n).collect());
        let pool = LabelledPool::new(&[(&f, &few)], 5000, 8).mixed_with(LabelledPool::new(&[(&f, &many)], 1, 0), 0.3);
        assert_eq!(pool.everything().positions.size(), [2 * (4 + 30), 3], "both pools, two receivers each");
        // Positions carry the snapshot index in x: the first pool's are below 4.
        let x = pool.batch(1).positions.select(1, 0);
        let second = x.ge(10.0).to_kind(Kind::Float).mean(Kind::Float).double_value(&[]);
        // Binomial share of 5000 rows: standard error 0.0065.
        assert!((second - 0.3).abs() < 0.03, "share from the second pool {second}");
        assert_eq!(x.lt(10.0).logical_and(&x.ge(4.0)).sum(Kind::Int64).int64_value(&[]), 0, "no other rows");
        let empty = LabelledPool::new(&[(&f, &[][..])], 10, 1).mixed_with(LabelledPool::new(&[(&f, &many)], 1, 0), 0.3);
        assert!(empty.batch(1).positions.select(1, 0).ge(10.0).all().int64_value(&[]) == 1, "an empty pool gives way");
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
