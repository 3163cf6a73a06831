//! Seeded, thread-count-independent CFRs.

use skysense_sim::{Cfr, Simulator, TargetState, Vec3};

use crate::util::shipped;

fn bits(cfrs: &[Cfr]) -> Vec<u32> {
    cfrs.iter().flat_map(|c| c.data.iter().flat_map(|z| [z.re.to_bits(), z.im.to_bits()])).collect()
}

#[test]
fn flight_cfrs_are_identical_for_one_and_two_threads() {
    let sim = Simulator::new(&shipped("ilmenau-twin"));
    let states: Vec<TargetState> = (0..12)
        .map(|i| TargetState { position: Vec3::new(10.0 + i as f64, 50.0, 15.0), velocity: Vec3::new(11.0, 0.0, 0.0) })
        .collect();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| sim.flight_cfrs(&states, 99))
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(one.len(), 12 * 3);
    assert_eq!(bits(&one), bits(&two));
    // The seed matters, and each CFR equals its single-call counterpart.
    assert_ne!(bits(&one), bits(&sim.flight_cfrs(&states, 100)));
    let seed = skysense_sim::snapshot_seed(99, 5, 2);
    assert_eq!(bits(&one[5 * 3 + 2..5 * 3 + 3]), bits(&[sim.cfr(2, &states[5], seed)]));
}
