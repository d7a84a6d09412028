//! Motion capture of one rigid body, as OptiTrack gives it: at its rate, with noise and
//! with dropouts while the body is hidden.

use super::{draw, Range, SceneConfig};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};

/// Motion capture of one rigid body: samples at its rate, with noise and dropouts.
pub struct Mocap {
    period: f64,
    noise_m: f64,
    noise_rad: f64,
    dropout_p: f64,
    dropout_s: Range,
    next: f64,
    blind_until: f64,
    rng: rand_pcg::Pcg64Mcg,
}

impl Mocap {
    /// A tracker with the scene's settings.
    pub fn new(cfg: &SceneConfig, seed: u64) -> Mocap {
        Mocap {
            period: 1.0 / cfg.mocap_hz,
            noise_m: cfg.mocap_noise_m,
            noise_rad: cfg.mocap_noise_rad,
            dropout_p: cfg.dropout_probability,
            dropout_s: cfg.dropout_s,
            next: 0.0,
            blind_until: -1.0,
            rng: rand_pcg::Pcg64Mcg::seed_from_u64(seed ^ 0x6d6f636170),
        }
    }

    /// The capture due at time t, if one is (and the body is seen).
    pub fn sample(&mut self, t: f64, truth: &Isometry3<f64>) -> Option<(f64, Isometry3<f64>)> {
        if t + 1e-12 < self.next {
            return None;
        }
        let stamp = self.next;
        self.next += self.period;
        if t < self.blind_until {
            return None;
        }
        if self.dropout_p > 0.0 && self.rng.random::<f64>() < self.dropout_p {
            self.blind_until = t + draw(&mut self.rng, self.dropout_s);
            return None;
        }
        let mut n = || -> f64 { StandardNormal.sample(&mut self.rng) };
        let dp = Vector3::new(n(), n(), n()) * self.noise_m;
        let dr = UnitQuaternion::from_scaled_axis(Vector3::new(n(), n(), n()) * self.noise_rad);
        Some((stamp, Isometry3::from_parts(Translation3::from(truth.translation.vector + dp), dr * truth.rotation)))
    }
}
