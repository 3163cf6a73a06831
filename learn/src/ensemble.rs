//! An ensemble of one method's models trained from different seeds ([`Ensemble`]): its estimate
//! is the members' mean, and its posterior the equal-weight mixture of theirs. Members that
//! start from other initial weights and noise streams err partly apart, so their mean errs
//! less than one of them; their mixture also carries the spread between them, which one
//! model's hypotheses do not.

use crate::error::{LearnError, Result};
use crate::inference::Sampling;
use crate::method::{Inputs, Method, Spread, Trained};

/// One method's trained models (at least one), used as one.
#[derive(Debug)]
pub struct Ensemble {
    members: Vec<Trained>,
}

impl Ensemble {
    /// The ensemble of `members`, which must be at least one and all of one method.
    pub fn new(members: Vec<Trained>) -> Result<Self> {
        let Some(first) = members.first() else { return Err(LearnError::Batch("an ensemble needs a member")) };
        if members.iter().any(|m| m.method() != first.method()) {
            return Err(LearnError::Batch("an ensemble's members must be of one method"));
        }
        Ok(Self { members })
    }

    /// Which method this is.
    pub fn method(&self) -> Method {
        self.members[0].method()
    }

    /// Position estimates (m), one per snapshot of `inputs`: the mean of the members'
    /// [`Trained::predict`] with `steps` sampling steps.
    pub fn predict(&mut self, inputs: &Inputs, steps: usize) -> Result<Vec<[f64; 3]>> {
        let each = self.members.iter_mut().map(|m| m.predict(inputs, steps)).collect::<Result<Vec<_>>>()?;
        Ok(mean_positions(&each))
    }

    /// Position estimates (m), one per snapshot of `inputs`: the mean of the members'
    /// [`Trained::predict_with`].
    pub fn predict_with(&mut self, inputs: &Inputs, sampling: Sampling) -> Result<Vec<[f64; 3]>> {
        let each = self.members.iter_mut().map(|m| m.predict_with(inputs, sampling)).collect::<Result<Vec<_>>>()?;
        Ok(mean_positions(&each))
    }

    /// The members' `n` hypotheses each per snapshot of `inputs` ([`Trained::hypotheses`]) as
    /// the mean and covariance of their equal-weight mixture ([`mixture_spread`]); `None` for
    /// methods that draw no hypotheses.
    pub fn hypotheses(&mut self, inputs: &Inputs, n: usize, sampling: Sampling) -> Result<Option<Vec<Spread>>> {
        let mut each = Vec::with_capacity(self.members.len());
        for member in &mut self.members {
            let Some(spread) = member.hypotheses(inputs, n, sampling)? else { return Ok(None) };
            each.push(spread);
        }
        Ok(Some(mixture_spread(&each)))
    }
}

/// The per-snapshot mean of several position lists (m), each with one position per snapshot.
fn mean_positions(each: &[Vec<[f64; 3]>]) -> Vec<[f64; 3]> {
    let k = each.len() as f64;
    (0..each[0].len()).map(|i| std::array::from_fn(|a| each.iter().map(|p| p[i][a]).sum::<f64>() / k)).collect()
}

/// The mean (m) and covariance (m^2) per snapshot of an equal-weight mixture of components
/// given by their own means and covariances (`each[k][i]`: component k at snapshot i): the mean
/// of the means, and the mean of the covariances plus the covariance of the means about their
/// mean (the law of total covariance).
pub fn mixture_spread(each: &[Vec<Spread>]) -> Vec<Spread> {
    let k = each.len() as f64;
    (0..each[0].len())
        .map(|i| {
            let mean: [f64; 3] = std::array::from_fn(|a| each.iter().map(|s| s[i].0[a]).sum::<f64>() / k);
            let cov = std::array::from_fn(|a| {
                std::array::from_fn(|b| {
                    each.iter().map(|s| s[i].1[a][b] + (s[i].0[a] - mean[a]) * (s[i].0[b] - mean[b])).sum::<f64>() / k
                })
            });
            (mean, cov)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mixture_of_two_points_apart_has_their_spread_and_the_components_own() {
        // Two components 2 m apart along x, each with 1 m^2 of variance on every axis: the
        // mixture's x variance is 1 + 1^2 (each mean is 1 m from the middle), y and z stay 1.
        let unit = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let each = vec![vec![([-1.0, 5.0, 0.0], unit)], vec![([1.0, 5.0, 0.0], unit)]];
        let (mean, cov) = mixture_spread(&each)[0];
        assert_eq!(mean, [0.0, 5.0, 0.0]);
        assert_eq!(cov, [[2.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
    }

    #[test]
    fn the_mixture_moments_are_those_of_the_pooled_draws() {
        // Three groups of draws, each summarized by its mean and population covariance: the
        // mixture's moments must be the pooled draws' mean and population covariance.
        let groups: Vec<Vec<[f64; 3]>> = (0..3)
            .map(|g| {
                (0..5)
                    .map(|j| {
                        let (g, j) = (g as f64, j as f64);
                        [g * 2.0 + j.sin(), g - j * 0.3, (g * j).cos() * 1.5]
                    })
                    .collect()
            })
            .collect();
        let moments = |draws: &[[f64; 3]]| -> Spread {
            let n = draws.len() as f64;
            let mean: [f64; 3] = std::array::from_fn(|a| draws.iter().map(|d| d[a]).sum::<f64>() / n);
            let cov = std::array::from_fn(|a| {
                std::array::from_fn(|b| draws.iter().map(|d| (d[a] - mean[a]) * (d[b] - mean[b])).sum::<f64>() / n)
            });
            (mean, cov)
        };
        let each: Vec<Vec<Spread>> = groups.iter().map(|g| vec![moments(g)]).collect();
        let pooled: Vec<[f64; 3]> = groups.concat();
        let (want_mean, want_cov) = moments(&pooled);
        let (mean, cov) = mixture_spread(&each)[0];
        for a in 0..3 {
            assert!((mean[a] - want_mean[a]).abs() < 1e-12);
            for b in 0..3 {
                assert!(
                    (cov[a][b] - want_cov[a][b]).abs() < 1e-12,
                    "cov[{a}][{b}]: {} against {}",
                    cov[a][b],
                    want_cov[a][b]
                );
            }
        }
    }

    #[test]
    fn the_estimate_is_the_members_mean() {
        let each = vec![vec![[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]], vec![[2.0, 4.0, -6.0], [1.0, 2.0, 5.0]]];
        assert_eq!(mean_positions(&each), [[1.0, 2.0, -3.0], [1.0, 2.0, 4.0]]);
    }
}
