//! The rest-to-rest speed profile of one straight leg, with bounded acceleration and jerk.
//!
//! The speed ramps up as `v(t) = v_p (3 u^2 - 2 u^3)` with `u = t / T_a` over the ramp time
//! `T_a`, cruises at the peak speed `v_p`, and ramps down symmetrically. Acceleration
//! `a = 6 v_p u (1 - u) / T_a` is continuous and zero at both ends of each ramp, so legs join
//! at rest with continuous position, velocity and acceleration. Peak acceleration is
//! `1.5 v_p / T_a` and peak jerk `6 v_p / T_a^2`, hence
//! `T_a = max(1.5 v_p / a_max, sqrt(6 v_p / j_max))`. When the leg is too short to reach the
//! speed limit, `v_p` is lowered until the two ramps alone cover it.

/// Distance (m), speed (m/s) and acceleration (m/s^2) along a leg at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AlongLeg {
    /// Distance travelled from the leg's start (m).
    pub distance_m: f64,
    /// Speed (m/s), never above the peak speed.
    pub speed_mps: f64,
    /// Signed acceleration along the leg (m/s^2).
    pub accel_mps2: f64,
}

/// A rest-to-rest profile over `length_m`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LegProfile {
    /// Leg length (m).
    pub length_m: f64,
    /// Peak speed v_p (m/s), at most the requested limit.
    pub peak_speed_mps: f64,
    /// Duration of each of the two ramps T_a (s).
    pub ramp_s: f64,
    /// Duration of the cruise at v_p (s).
    pub cruise_s: f64,
}

fn ramp_time(speed: f64, max_accel: f64, max_jerk: f64) -> f64 {
    (1.5 * speed / max_accel).max((6.0 * speed / max_jerk).sqrt())
}

impl LegProfile {
    /// The fastest profile over `length_m` (m) within `max_speed` (m/s), `max_accel` (m/s^2)
    /// and `max_jerk` (m/s^3), all positive.
    pub fn new(length_m: f64, max_speed: f64, max_accel: f64, max_jerk: f64) -> LegProfile {
        let covers = |v: f64| v * ramp_time(v, max_accel, max_jerk); // distance of both ramps
        let peak = if covers(max_speed) <= length_m {
            max_speed
        } else {
            let (mut lo, mut hi) = (0.0, max_speed);
            for _ in 0..100 {
                let mid = 0.5 * (lo + hi);
                if covers(mid) <= length_m {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            lo
        };
        let ramp_s = if peak > 0.0 { ramp_time(peak, max_accel, max_jerk) } else { 0.0 };
        let cruise_s = if peak > 0.0 { ((length_m - peak * ramp_s) / peak).max(0.0) } else { 0.0 };
        LegProfile { length_m, peak_speed_mps: peak, ramp_s, cruise_s }
    }

    /// Total duration 2 T_a + cruise (s).
    pub fn duration_s(&self) -> f64 {
        2.0 * self.ramp_s + self.cruise_s
    }

    fn ramp_up(&self, t: f64) -> AlongLeg {
        let (v, ta) = (self.peak_speed_mps, self.ramp_s);
        let u = (t / ta).clamp(0.0, 1.0);
        AlongLeg {
            distance_m: v * ta * (u.powi(3) - 0.5 * u.powi(4)),
            speed_mps: v * u * u * (3.0 - 2.0 * u),
            accel_mps2: 6.0 * v * u * (1.0 - u) / ta,
        }
    }

    /// The state at time `t` (s) after the leg's start, clamped to [0, duration].
    pub fn at(&self, t: f64) -> AlongLeg {
        if self.ramp_s <= 0.0 {
            return AlongLeg { distance_m: 0.0, speed_mps: 0.0, accel_mps2: 0.0 };
        }
        let t = t.clamp(0.0, self.duration_s());
        let cruise_end = self.ramp_s + self.cruise_s;
        if t <= self.ramp_s {
            self.ramp_up(t)
        } else if t <= cruise_end {
            let start = self.ramp_up(self.ramp_s).distance_m;
            AlongLeg {
                distance_m: start + self.peak_speed_mps * (t - self.ramp_s),
                speed_mps: self.peak_speed_mps,
                accel_mps2: 0.0,
            }
        } else {
            let mirror = self.ramp_up(self.duration_s() - t);
            AlongLeg {
                distance_m: self.length_m - mirror.distance_m,
                speed_mps: mirror.speed_mps,
                accel_mps2: -mirror.accel_mps2,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_leg_cruises_at_the_limit_and_short_leg_stays_below_it() {
        let long = LegProfile::new(100.0, 11.0, 3.0, 5.0);
        assert_eq!(long.peak_speed_mps, 11.0);
        assert!((long.at(long.duration_s()).distance_m - 100.0).abs() < 1e-9);
        let short = LegProfile::new(2.0, 11.0, 3.0, 5.0);
        assert!(short.peak_speed_mps < 11.0 && short.cruise_s < 1e-6);
        assert!((short.at(short.duration_s()).distance_m - 2.0).abs() < 1e-6);
        for p in [long, short] {
            let n = 20_000;
            let dt = p.duration_s() / n as f64;
            let mut max_jerk: f64 = 0.0;
            for i in 0..n {
                let (a, b) = (p.at(i as f64 * dt), p.at((i + 1) as f64 * dt));
                assert!(a.speed_mps <= 11.0 + 1e-12 && a.accel_mps2.abs() <= 3.0 + 1e-9);
                // Independent route: speed and acceleration are the finite differences.
                let mid = p.at((i as f64 + 0.5) * dt);
                assert!(((b.distance_m - a.distance_m) / dt - mid.speed_mps).abs() < 1e-6);
                assert!(((b.speed_mps - a.speed_mps) / dt - mid.accel_mps2).abs() < 1e-4);
                max_jerk = max_jerk.max(((b.accel_mps2 - a.accel_mps2) / dt).abs());
            }
            assert!(max_jerk <= 5.0 + 1e-3, "jerk {max_jerk}");
        }
    }
}
