//! One episode: the person and the teacher, drawn from a seed (see the crate's page for
//! what each phase is, and the sign convention of the forces).

use super::{draw, Range, SceneConfig, Situation, LEG_LENGTH, TABLE_SIDE, THREADS};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};

/// Smooth step from 0 (at a) to 1 (at b).
pub fn smoothstep(a: f64, b: f64, t: f64) -> f64 {
    if t <= a {
        0.0
    } else if t >= b {
        1.0
    } else {
        let u = (t - a) / (b - a);
        u * u * (3.0 - 2.0 * u)
    }
}

/// A push held for a while: 0 outside [a, b]; a smooth rise over the first 30 %, held at 1,
/// a smooth fall over the last 30 %. A person moving a table pushes it to where they want
/// it and holds it there a moment; the held part is quasi-static (the teacher's spring
/// balances the push), the ramps are slow against the compliant spring's resonance.
fn plateau(a: f64, b: f64, t: f64) -> f64 {
    let r = 0.3 * (b - a);
    smoothstep(a, a + r, t) * (1.0 - smoothstep(b - r, b, t))
}

struct Push {
    start: f64,
    end: f64,
    dir: f64,
    lift: f64,
    force: f64,
    turn: f64,
}

/// A draw from the range with a random sign (a turn either way).
fn draw_signed(r: &mut rand_pcg::Pcg64Mcg, range: Range) -> f64 {
    draw(r, range) * if r.random::<bool>() { 1.0 } else { -1.0 }
}

/// One episode of the person and the teacher, drawn from a seed.
pub struct Episode {
    /// The situation.
    pub situation: Situation,
    home: Isometry3<f64>,
    /// End of the compliant phase, s.
    pub t1: f64,
    /// End of the transition, s.
    pub t2: f64,
    /// End of the episode, s.
    pub t3: f64,
    pushes: Vec<Push>,
    insert: f64,
    push_depth: f64,
    push_offset: Vector3<f64>,
    screw: f64,
    screw_hz: f64,
    wobble: (f64, f64),
    hand: [(Vector3<f64>, f64, f64); 2],
    grip: Vector3<f64>,
    place: Vector3<f64>,
    turn: f64,
    k_compliant: Matrix3<f64>,
    k_stiff: Matrix3<f64>,
    teacher_mass: f64,
    rest: Isometry3<f64>,
    /// Where the person holds the leg while the arm holds the table.
    held: Option<Isometry3<f64>>,
    /// Where the teacher holds the table once they stiffen (its pose then).
    anchor: Option<Isometry3<f64>>,
    /// How stiff the person last felt the arm, reproducing.
    felt: Option<f64>,
}

impl Episode {
    /// An episode around `home`, the table (tool) pose at its start.
    pub fn new(cfg: &SceneConfig, situation: Situation, home: Isometry3<f64>, seed: u64) -> Episode {
        let mut r = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
        let t1 = draw(&mut r, cfg.compliant_s);
        let t2 = t1 + draw(&mut r, cfg.transition_s);
        let t3 = t2 + draw(&mut r, cfg.stiff_s);
        // the person takes the table to where they will work (the place), turning it as
        // they go, and holds it there (SceneConfig::pushes adds pushes in random
        // directions first)
        let mid = t1 * draw(&mut r, (0.4, 0.6));
        let mut pushes = vec![];
        let windows: &[(f64, f64)] = if cfg.pushes { &[(0.0, mid)] } else { &[] };
        for &(a, b) in windows {
            pushes.push(Push {
                start: a,
                end: b,
                dir: r.random_range(0.0..std::f64::consts::TAU),
                // up or down as well: the person brings the table to a working height
                lift: r.random_range(-0.7..0.7),
                force: draw(&mut r, cfg.push_n),
                turn: draw_signed(&mut r, cfg.turn_nm),
            });
        }
        let person = |r: &mut rand_pcg::Pcg64Mcg, k: [f64; 3]| -> Matrix3<f64> {
            let f = |r: &mut rand_pcg::Pcg64Mcg| 1.0 + r.random_range(-cfg.teacher_spread..=cfg.teacher_spread);
            let d = Vector3::new(k[0] * f(r), k[1] * f(r), k[2] * f(r));
            let rt = home.rotation.to_rotation_matrix();
            rt * Matrix3::from_diagonal(&d) * rt.transpose()
        };
        let k_compliant = person(&mut r, cfg.teacher_compliant);
        let k_stiff = person(&mut r, cfg.teacher_stiff);
        // While the table is moved, the next leg waits on a stand beside the robot, where
        // the person put it down: the same place every time, give or take a few
        // centimetres and degrees.
        let jitter = |r: &mut rand_pcg::Pcg64Mcg, a: f64| r.random_range(-a..=a);
        let rest = Isometry3::from_parts(
            Translation3::from(Vector3::from(cfg.stand_m) + Vector3::new(jitter(&mut r, 0.03), jitter(&mut r, 0.03), jitter(&mut r, 0.01))),
            home.rotation * UnitQuaternion::from_euler_angles(jitter(&mut r, 0.08), jitter(&mut r, 0.08), jitter(&mut r, 0.3)),
        );
        let sp = cfg.place_spread_m;
        let offset = Vector3::new(r.random_range(-sp..=sp), r.random_range(-sp..=sp), r.random_range(-sp / 2.0..=sp / 2.0));
        let place = home.translation.vector
            + match cfg.place_corner {
                // the octant of the corner: the same draw, folded onto the corner's signs
                Some(c) => {
                    let signs = [[1.0, 1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]][c.min(3)];
                    Vector3::new(offset.x.abs() * signs[0], offset.y.abs() * signs[1], offset.z.abs() * signs[2])
                }
                None => offset,
            };
        // the free hand: two slow sinusoids (0.08–0.25 Hz, well below the compliant
        // resonance) along random directions
        let mut hand = [(Vector3::zeros(), 0.0, 0.0); 2];
        for h in &mut hand {
            let dir = Vector3::new(r.random_range(-1.0..1.0), r.random_range(-1.0..1.0), r.random_range(-1.0..1.0));
            let dir = if dir.norm() > 1e-3 { dir.normalize() } else { Vector3::x() };
            *h = (dir * draw(&mut r, cfg.hand_n), r.random_range(0.08..0.25), r.random_range(0.0..std::f64::consts::TAU));
        }
        // where the person holds the table: a point on the edge of the side they stand at
        // (table frame); their hands' forces act there, so they turn it about the tool too
        let side = f64::from(r.random_range(0..4u8)) * std::f64::consts::FRAC_PI_2;
        let along = r.random_range(-0.2..=0.2);
        let grip = Rotation3::from_axis_angle(&Vector3::z_axis(), side) * Vector3::new(TABLE_SIDE / 2.0, along, 0.0);
        Episode {
            situation,
            home,
            grip,
            t1,
            t2,
            t3,
            pushes,
            insert: draw(&mut r, cfg.insert_n),
            push_depth: draw(&mut r, cfg.push_depth),
            push_offset: Vector3::new(jitter(&mut r, cfg.push_offset_m), jitter(&mut r, cfg.push_offset_m), 0.0),
            screw: draw(&mut r, cfg.screw_nm),
            screw_hz: draw(&mut r, (0.5, 0.9)),
            wobble: (draw(&mut r, cfg.wobble_n), r.random_range(0.0..std::f64::consts::TAU)),
            hand,
            k_compliant,
            k_stiff,
            teacher_mass: cfg.teacher_mass,
            rest,
            held: None,
            anchor: None,
            felt: None,
            place,
            turn: draw_signed(&mut r, cfg.turn_nm),
        }
    }

    /// The episode's length, s.
    pub fn duration(&self) -> f64 {
        self.t3
    }

    /// The home pose (the table at the start).
    pub fn home(&self) -> &Isometry3<f64> {
        &self.home
    }

    fn thread(&self) -> Vector3<f64> {
        match self.situation {
            Situation::Leg(i) | Situation::UpsideDown(i) => Vector3::from(THREADS[i % 4]),
            Situation::Center => Vector3::zeros(),
        }
    }

    /// How far the behaviour has gone from compliant (0) to stiff (1).
    pub fn blend(&self, t: f64) -> f64 {
        let (a, b) = self.blend_window();
        smoothstep(a, b, t)
    }

    /// When the teacher stiffens: over the second half of the hand-over, as the thread
    /// meets the leg, until a little after (stiffening while the table still moves would
    /// shake it).
    pub fn blend_window(&self) -> (f64, f64) {
        let h = self.t2 - self.t1;
        (self.t1 + 0.5 * h, self.t2 + 0.3 * h)
    }

    /// The teacher's stiffness: compliant, then stiff, blended smoothly (the ground truth).
    pub fn teacher_stiffness(&self, t: f64) -> Matrix3<f64> {
        let w = self.blend(t);
        self.k_compliant * (1.0 - w) + self.k_stiff * w
    }

    /// The teacher's damping for that stiffness: 2ζ√(K m), ζ = 0.8.
    pub fn teacher_damping(&self, t: f64) -> Matrix3<f64> {
        let k = self.teacher_stiffness(t);
        let e = nalgebra::SymmetricEigen::new(k);
        let d = e.eigenvalues.map(|l| 2.0 * 0.8 * (l.max(0.0) * self.teacher_mass).sqrt());
        e.eigenvectors * Matrix3::from_diagonal(&d) * e.eigenvectors.transpose()
    }

    /// Where the person takes the table to screw.
    pub fn place(&self) -> Vector3<f64> {
        self.place
    }

    /// The stiff spring's rest position: where the table is when the teacher starts to
    /// stiffen (they hold it where it is), the place until then.
    pub fn anchor(&self) -> Vector3<f64> {
        self.anchor.map_or(self.place, |a| a.translation.vector)
    }

    /// The teacher's wrench on the arm (base frame, at the tool) given the tool pose and
    /// velocity: two springs, the compliant one about home (where the arm started) and
    /// the stiff one about where the table is when the teacher starts to stiffen,
    /// weighted by the blend w, so the spring force is Σ h K (µ − x) of Eq. (5) with
    /// h = [1 − w, w].
    pub fn teacher_wrench(&mut self, t: f64, tool: &Isometry3<f64>, v: &Vector3<f64>) -> [f64; 6] {
        let w = self.blend(t);
        let x = &tool.translation.vector;
        if self.anchor.is_none() && t >= self.blend_window().0 {
            self.anchor = Some(*tool);
        }
        let f = self.k_compliant * (self.home.translation.vector - x) * (1.0 - w) + self.k_stiff * (self.anchor() - x) * w
            - self.teacher_damping(t) * v;
        [f.x, f.y, f.z, 0.0, 0.0, 0.0]
    }

    /// The force with which the person holds the table at the place against the
    /// compliant spring: taken up as they move it there, let go as the teacher stiffens.
    /// Reproducing, they let go on that same schedule, not when they feel the arm hold:
    /// a person who kept holding until then would keep the scene looking like the table
    /// being moved, to the policy as to a teacher.
    fn holding_force(&self, t: f64) -> Vector3<f64> {
        let take = smoothstep(self.mid_push_end(), self.t1, t);
        self.k_compliant * (self.place - self.home.translation.vector) * (take * (1.0 - self.blend(t)))
    }

    fn mid_push_end(&self) -> f64 {
        self.pushes.last().map(|p| p.end).unwrap_or(0.0)
    }

    /// The turn the person gives the table while taking it to the place, N·m.
    fn turning(&self, t: f64) -> f64 {
        self.turn * plateau(self.mid_push_end(), self.t1, t)
    }

    /// The person's wrench on the table, base frame, about the tool origin.
    pub fn partner_wrench(&self, t: f64, tool: &Isometry3<f64>) -> [f64; 6] {
        let rt = tool.rotation;
        let mut f = Vector3::zeros();
        for (amp, hz, phase) in &self.hand {
            f += amp * ((std::f64::consts::TAU * hz * t + phase).sin() * smoothstep(0.0, 0.5, t));
        }
        f += self.holding_force(t);
        // the hand that holds (and rests on) the table does so at the grip on its edge
        let mut tau = (rt * self.grip).cross(&f);
        tau += rt * Vector3::z() * self.turning(t);
        if t < self.t1 {
            for p in &self.pushes {
                let b = plateau(p.start, p.end, t);
                if b == 0.0 {
                    continue;
                }
                // push on the edge towards the centre, and up or down
                let edge = Vector3::new(p.dir.cos(), p.dir.sin(), 0.0) * (TABLE_SIDE / 2.0);
                let fl = (-edge.normalize() * p.lift.cos() + Vector3::z() * p.lift.sin()) * (p.force * b);
                let fw = rt * fl;
                let r = rt * edge;
                f += fw;
                tau += r.cross(&fw) + rt * Vector3::z() * (p.turn * b);
            }
        } else if t >= self.t2 {
            // the leg meets the thread: the person pushes it in, gradually (a second's rise,
            // slow against the stiff spring's resonance), and screws
            let s = t - self.t2;
            let n = rt * Vector3::z();
            // the push swells with each turn (in phase with the screwing torque's strokes)
            let turn = std::f64::consts::TAU * self.screw_hz * s;
            let ins = self.insert * smoothstep(0.0, 1.0, s) * (1.0 + self.push_depth * smoothstep(0.5, 1.0, s) * turn.sin());
            let screw = self.screw * smoothstep(0.5, 1.0, s) * turn.sin();
            let wob = rt
                * Vector3::new((self.wobble.1 + 2.1 * s).cos(), (self.wobble.1 + 2.1 * s).sin(), 0.0)
                * (self.wobble.0 * smoothstep(0.0, 1.0, s));
            let upside = matches!(self.situation, Situation::UpsideDown(_));
            // upside down, the leg cannot engage: the person pushes but cannot screw
            let fw = n * ins + wob;
            let r = rt * (self.thread() + self.push_offset);
            f += fw;
            tau += r.cross(&fw) + if upside { Vector3::zeros() } else { n * screw };
        }
        [f.x, f.y, f.z, tau.x, tau.y, tau.z]
    }

    /// What the person feels of the arm's stiffness `k` (3×3, N/m) this step, reproducing:
    /// how far its trace has gone from this person's compliant level to their stiff one,
    /// in [0, 1]. When demonstrating they feel the teacher's blend.
    pub fn feel(&mut self, k: &Matrix3<f64>) {
        let (c, s) = (self.k_compliant.trace(), self.k_stiff.trace());
        let w = if s > c { ((k.trace() - c) / (s - c)).clamp(0.0, 1.0) } else { 1.0 };
        self.felt = w.is_finite().then_some(w);
    }

    /// The leg's true pose (its middle, z from the foot to the screw end) with the table
    /// (tool) at `tool`: lying where the person left it while the table is moved, picked
    /// up and brought to its thread where the thread is, kept there as the table moves
    /// until the arm holds the table (the person feels it stiffen past half way), then
    /// held still while the person pushes and turns it, for as long as the arm holds it.
    /// The table's give under the arm's stiffness thus shows as the tool moving relative
    /// to the leg: what makes the stiffness observable from the leg's frame. Upside down,
    /// the leg is turned end over end about its x axis: its foot is at the thread, its
    /// body still below the table.
    pub fn leg_pose(&mut self, t: f64, tool: &Isometry3<f64>) -> Isometry3<f64> {
        let carry = smoothstep(self.t1, self.t2, t);
        if carry <= 0.0 {
            return self.rest;
        }
        // where a teacher holds the table, the thread is where they hold it
        let table = self.anchor.unwrap_or(*tool);
        let rot = match self.situation {
            Situation::UpsideDown(_) => {
                table.rotation * UnitQuaternion::from_rotation_matrix(&Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI))
            }
            _ => table.rotation,
        };
        // the leg stands below the table, its screw end at the thread (the person pushes
        // it up, along the table's z)
        let middle = table.translation.vector + table.rotation * (self.thread() - Vector3::new(0.0, 0.0, LEG_LENGTH / 2.0));
        let at_thread = Isometry3::from_parts(Translation3::from(middle), rot);
        if carry >= 1.0 {
            // held still while the arm holds the table; where the arm gives way, the leg
            // (in its thread) goes with the table until the arm holds it again
            if self.felt.unwrap_or_else(|| self.blend(t)) >= 0.5 {
                return *self.held.get_or_insert(at_thread);
            }
            self.held = None;
            return at_thread;
        }
        let p = self.rest.translation.vector * (1.0 - carry) + at_thread.translation.vector * carry;
        let q = self.rest.rotation.try_slerp(&at_thread.rotation, carry, 1e-9).unwrap_or(if carry < 0.5 {
            self.rest.rotation
        } else {
            at_thread.rotation
        });
        Isometry3::from_parts(Translation3::from(p), q)
    }
}
