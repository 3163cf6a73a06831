//! Which training snapshots keep their labels: per flight, `round(fraction * n_train)` (at least
//! one) drawn without replacement from that flight's training part, with a seed.

use rand::seq::index::sample;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Indices (into the corpus' snapshots, ascending) of the labelled snapshots. `flights` gives
/// each snapshot's flight, `train` its split; a flight without training snapshots gives none.
pub fn select_labels(flights: &[i32], train: &[bool], fraction: f64, seed: u64) -> Vec<usize> {
    let mut by_flight: std::collections::BTreeMap<i32, Vec<usize>> = Default::default();
    for (i, (&f, &t)) in flights.iter().zip(train).enumerate() {
        if t {
            by_flight.entry(f).or_default().push(i);
        }
    }
    let mut labelled: Vec<usize> = by_flight
        .into_iter()
        .flat_map(|(flight, candidates)| {
            let count = ((fraction * candidates.len() as f64).round() as usize).clamp(1, candidates.len());
            let mut rng = ChaCha8Rng::seed_from_u64(seed ^ (flight as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            sample(&mut rng, candidates.len(), count).into_iter().map(|j| candidates[j]).collect::<Vec<_>>()
        })
        .collect();
    labelled.sort_unstable();
    labelled
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_come_from_training_frames_in_the_requested_share() {
        let flights: Vec<i32> = (0..3000).map(|i| i / 1000).collect();
        let train: Vec<bool> = (0..3000).map(|i| (100..900).contains(&(i % 1000))).collect();
        let labels = select_labels(&flights, &train, 0.01, 3);
        assert_eq!(labels.len(), 3 * 8);
        assert!(labels.iter().all(|&i| train[i]));
        for f in 0..3 {
            assert_eq!(labels.iter().filter(|&&i| flights[i] == f).count(), 8);
        }
        assert_eq!(labels, select_labels(&flights, &train, 0.01, 3), "seeded");
        assert_ne!(labels, select_labels(&flights, &train, 0.01, 4));
        // A tiny fraction still labels one snapshot per flight.
        assert_eq!(select_labels(&flights, &train, 1e-6, 3).len(), 3);
    }
}
