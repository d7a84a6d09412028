//! The table, the legs, motion capture and one randomised episode.
//!
//! - this file: the table and its legs, the situations, the scene's settings;
//! - [`Episode`] (`episode.rs`): the person (moving the table, bringing and screwing a leg) and the
//!   teacher (the virtual spring of known stiffness) over one episode;
//! - [`Mocap`] (`mocap.rs`): the motion capture of one rigid body (rate, noise, dropouts).

mod episode;
mod mocap;

pub use episode::{smoothstep, Episode};
pub use mocap::Mocap;

use rand::Rng;
use serde::Deserialize;

/// Side of the square table top, m.
pub const TABLE_SIDE: f64 = 0.55;
/// The four threads in the table (tool) frame, m: 7.5 cm in from each edge.
pub const THREADS: [[f64; 3]; 4] = [[0.2, 0.2, 0.0], [-0.2, 0.2, 0.0], [-0.2, -0.2, 0.0], [0.2, -0.2, 0.0]];
/// Length of a leg, m. Its motion-capture rigid body has its origin at the leg's middle
/// (where the markers' centroid is) and its z axis from the foot to the screw end.
pub const LEG_LENGTH: f64 = 0.4;

/// What the person does with the leg.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
pub enum Situation {
    /// Screws leg i (0–3) into its own thread.
    Leg(usize),
    /// Offers a leg at the table's centre, where there is no thread (never demonstrated).
    Center,
    /// Holds leg i upside down at its correct thread (never demonstrated).
    UpsideDown(usize),
}

/// A range [min, max] a quantity is drawn from, uniformly.
pub type Range = (f64, f64);

/// The scene's settings (all ranges are drawn from per episode, with the seed).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SceneConfig {
    /// Duration of moving and turning the table, s.
    pub compliant_s: Range,
    /// Duration of bringing the leg to its thread, s.
    pub transition_s: Range,
    /// Duration of inserting and screwing, s.
    pub stiff_s: Range,
    /// Peak force of a push on the table's edge, N.
    pub push_n: Range,
    /// Peak torque of a turn about the table's normal, N·m.
    pub turn_nm: Range,
    /// Whether the person first pushes the table about in a random direction before
    /// taking it to the place.
    pub pushes: bool,
    /// Insertion force along the thread axis, N.
    pub insert_n: Range,
    /// Screwing torque about the thread axis, N·m.
    pub screw_nm: Range,
    /// How much the push along the thread rises and falls with each turn of the leg,
    /// relative to its mean: a person turning a leg in by hand pushes as they turn and
    /// eases off as they take a new grip, some steadily, some much more (0 to 0.9).
    pub push_depth: Range,
    /// Sideways force of the person working the leg while screwing, N.
    pub wobble_n: Range,
    /// How far from the thread's axis the push on the leg reaches the table, m (at most,
    /// per person, in the table's plane): the leg tilts in its thread, more for one
    /// person than another, so its push also turns the table.
    pub push_offset_m: f64,
    /// Force of the person's free hand resting on the table throughout, N (slowly
    /// varying, in every direction).
    pub hand_n: Range,
    /// Where the next leg waits while the table is moved: a stand in the lab, base frame, m.
    pub stand_m: [f64; 3],
    /// How far from the home pose the person takes the table to screw, m (per axis).
    pub place_spread_m: f64,
    /// Where in the workspace the person takes the table, for a designed set of
    /// demonstrations: `Some(c)` draws the place within the octant of corner c (0–3) of a
    /// tetrahedron inscribed in the ±`place_spread_m` box, (+,+,+), (+,−,−), (−,+,−),
    /// (−,−,+); `None` anywhere in the box. Four screwings of a leg at the four corners
    /// span the workspace in every direction, where four random places may all but share
    /// a plane.
    pub place_corner: Option<usize>,
    /// The teacher's compliant stiffness, eigenvalues along the table's x, y, z, N/m.
    pub teacher_compliant: [f64; 3],
    /// The teacher's stiff stiffness, along the table's x, y, z (z: the thread axis), N/m.
    pub teacher_stiff: [f64; 3],
    /// Person-to-person spread of the teacher's stiffness (relative, uniform ±).
    pub teacher_spread: f64,
    /// Mass for the teacher's damping 2ζ√(K m), kg.
    pub teacher_mass: f64,
    /// Motion-capture rate, Hz.
    pub mocap_hz: f64,
    /// Motion-capture position noise, m.
    pub mocap_noise_m: f64,
    /// Motion-capture orientation noise, rad.
    pub mocap_noise_rad: f64,
    /// Probability that a capture starts a dropout.
    pub dropout_probability: f64,
    /// Length of a dropout, s.
    pub dropout_s: Range,
}

/// The defaults: motion capture of OptiTrack grade for a rigid body (0.2 mm, 1 mrad),
/// pushes of a few newtons to move the table, a quick hand-over of the leg. With pushes of
/// 8–14 N or a 1.5–2 s hand-over, the moving phase alone takes two or three of five
/// components and two legs share one (`cargo run --release -p supple-assembly --example
/// learn` with `SUPPLE_SCENE` shows it).
impl Default for SceneConfig {
    fn default() -> Self {
        SceneConfig {
            compliant_s: (2.0, 3.0),
            transition_s: (0.4, 0.6),
            stiff_s: (5.0, 6.0),
            push_n: (3.0, 6.0),
            turn_nm: (0.2, 0.5),
            pushes: false,
            insert_n: (12.0, 22.0),
            screw_nm: (0.8, 1.8),
            push_depth: (0.2, 0.6),
            wobble_n: (2.0, 5.0),
            push_offset_m: 0.015,
            hand_n: (0.5, 2.0),
            stand_m: [-0.28, -0.35, 0.3],
            place_spread_m: 0.08,
            place_corner: None,
            teacher_compliant: [120.0, 150.0, 180.0],
            teacher_stiff: [1400.0, 1700.0, 2600.0],
            teacher_spread: 0.1,
            teacher_mass: 6.0,
            mocap_hz: 30.0,
            mocap_noise_m: 0.0002,
            mocap_noise_rad: 0.001,
            dropout_probability: 0.01,
            dropout_s: (0.1, 0.3),
        }
    }
}

impl SceneConfig {
    /// Checks every range and value, naming the first that is out of range.
    pub fn check(&self) -> Result<(), String> {
        let ranges = [
            ("compliant_s", self.compliant_s, 0.1, 120.0),
            ("transition_s", self.transition_s, 0.1, 60.0),
            ("stiff_s", self.stiff_s, 0.5, 120.0),
            ("push_n", self.push_n, 0.0, 100.0),
            ("turn_nm", self.turn_nm, 0.0, 20.0),
            ("insert_n", self.insert_n, 0.0, 100.0),
            ("screw_nm", self.screw_nm, 0.0, 20.0),
            ("push_depth", self.push_depth, 0.0, 0.9),
            ("wobble_n", self.wobble_n, 0.0, 50.0),
            ("hand_n", self.hand_n, 0.0, 50.0),
            ("dropout_s", self.dropout_s, 0.0, 5.0),
        ];
        for (name, (lo, hi), min, max) in ranges {
            if !(lo.is_finite() && hi.is_finite() && min <= lo && lo <= hi && hi <= max) {
                return Err(format!("{name} is ({lo}, {hi}); expected {min} ≤ min ≤ max ≤ {max}"));
            }
        }
        if let Some(c) = self.place_corner {
            if c > 3 {
                return Err(format!("place_corner is Some({c}); expected None or Some(0) to Some(3), a corner of the tetrahedron"));
            }
        }
        if !self.stand_m.iter().all(|v| v.is_finite() && v.abs() <= 2.0) {
            return Err(format!("stand_m is {:?}; expected a position within 2 m of the robot's base", self.stand_m));
        }
        for (name, v) in [("teacher_compliant", self.teacher_compliant), ("teacher_stiff", self.teacher_stiff)] {
            if !v.iter().all(|k| k.is_finite() && *k > 0.0 && *k <= 5000.0) {
                return Err(format!("{name} is {v:?}; expected stiffnesses in (0, 5000] N/m (the LWR's range)"));
            }
        }
        let scalars = [
            ("place_spread_m", self.place_spread_m, 0.0, 0.3),
            ("push_offset_m", self.push_offset_m, 0.0, 0.1),
            ("teacher_spread", self.teacher_spread, 0.0, 0.5),
            ("teacher_mass", self.teacher_mass, 0.1, 50.0),
            ("mocap_hz", self.mocap_hz, 1.0, 1000.0),
            ("mocap_noise_m", self.mocap_noise_m, 0.0, 0.05),
            ("mocap_noise_rad", self.mocap_noise_rad, 0.0, 0.5),
            ("dropout_probability", self.dropout_probability, 0.0, 0.5),
        ];
        for (name, v, min, max) in scalars {
            if !(v.is_finite() && v >= min && v <= max) {
                return Err(format!("{name} is {v}; expected a value in [{min}, {max}]"));
            }
        }
        Ok(())
    }
}

/// A uniform draw from the range (its low end where the range is empty).
pub(crate) fn draw(r: &mut rand_pcg::Pcg64Mcg, (lo, hi): Range) -> f64 {
    if hi > lo {
        r.random_range(lo..hi)
    } else {
        lo
    }
}
