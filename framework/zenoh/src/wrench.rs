//! The latest wrench on a Zenoh key, for a tool that applies it outside a pipeline (the
//! simulated KRC of `supple sim krc` takes the scene's push from another host this way).

use crate::tap::{Tap, TapSample};
use crate::ZenohOptions;
use std::sync::mpsc::Receiver;
use std::time::Instant;
use supple_msgs::{Msg, MsgType};

/// The latest wrench from a Zenoh key: decoded, refused when it does not decode or is not
/// finite (counted), and none once the key is silent.
pub struct LatestWrench {
    _tap: Tap,
    samples: Receiver<TapSample>,
    latest: Option<(Instant, [f64; 6])>,
    /// Wrenches taken.
    pub taken: u64,
    /// Samples refused: not a WrenchStamped in CDR, or not finite.
    pub refused: u64,
}

impl LatestWrench {
    /// How long a wrench holds without a new sample, s.
    pub const SILENT_S: f64 = 0.5;

    /// Subscribes to `key` on a session opened with `options`.
    pub fn open(key: &str, options: &ZenohOptions) -> Result<LatestWrench, String> {
        let mut tap = Tap::open(options)?;
        let samples = tap.subscribe(key)?;
        Ok(LatestWrench { _tap: tap, samples, latest: None, taken: 0, refused: 0 })
    }

    /// The wrench now (force, torque), as its samples give it; zero once the key has been
    /// silent for [`Self::SILENT_S`]. The first refusal is logged, the later ones counted.
    pub fn now(&mut self) -> [f64; 6] {
        while let Ok(s) = self.samples.try_recv() {
            match MsgType::WrenchStamped.decode(&s.payload) {
                Ok(Msg::WrenchStamped(w)) => {
                    let (f, t) = (&w.wrench.force, &w.wrench.torque);
                    let v = [f.x, f.y, f.z, t.x, t.y, t.z];
                    if v.iter().all(|x| x.is_finite()) {
                        self.latest = Some((s.arrived, v));
                        self.taken += 1;
                        continue;
                    }
                    if self.refused == 0 {
                        tracing::warn!("{}: a wrench with a NaN or an infinity: refused (and those after, counted)", s.key);
                    }
                }
                Ok(_) | Err(_) => {
                    if self.refused == 0 {
                        tracing::warn!(
                            "{}: {} bytes that are no WrenchStamped (CDR): refused (and those after, counted)",
                            s.key,
                            s.payload.len()
                        );
                    }
                }
            }
            self.refused += 1;
        }
        match self.latest {
            Some((at, w)) if at.elapsed().as_secs_f64() < Self::SILENT_S => w,
            _ => [0.0; 6],
        }
    }
}
