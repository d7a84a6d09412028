//! A picture of one scene without Foxglove: the SceneUpdate's primitives in two
//! orthographic views of the base frame (from the front, x–z, and from above, x–y), as
//! plain SVG (no fonts to load, no network to view). Cylinders are drawn as their
//! outlines, ellipsoids as their silhouettes (the projection of an ellipsoid with axes R
//! and radii r is the ellipse of the 2×2 block of R diag(r²) Rᵀ), boxes as their
//! projected corners' hull, arrows as a shaft and a head. For the README and for a look
//! at a recording on a machine without a viewer (`cargo run -p supple-scene-view
//! --example snapshot`).

use nalgebra::{Matrix2, Matrix3, SymmetricEigen, UnitQuaternion, Vector2, Vector3};
use std::fmt::Write as _;
use supple_msgs::scene::{Color, ShapePrimitive};
use supple_msgs::{Pose, SceneUpdate};

/// One view: which base axes go right and up, and its title.
struct View {
    right: usize,
    up: usize,
    title: &'static str,
}

const VIEWS: [View; 2] =
    [View { right: 0, up: 2, title: "from the front (x right, z up)" }, View { right: 0, up: 1, title: "from above (x right, y up)" }];
const PANEL: f64 = 420.0;
const MARGIN: f64 = 24.0;

fn rot(p: &Pose) -> Matrix3<f64> {
    let o = p.orientation;
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(o.w, o.x, o.y, o.z)).to_rotation_matrix().into_inner()
}

fn at(p: &Pose) -> Vector3<f64> {
    Vector3::new(p.position.x, p.position.y, p.position.z)
}

fn colour(c: &Color) -> (String, f64) {
    let ch = |v: f64| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    (format!("#{:02x}{:02x}{:02x}", ch(c.r), ch(c.g), ch(c.b)), c.a.clamp(0.0, 1.0))
}

/// Draws the scene in two views side by side, `extent` metres across each, centred at
/// `centre` (base frame).
pub fn svg(scene: &SceneUpdate, centre: [f64; 3], extent: f64, title: &str) -> String {
    let w = 2.0 * PANEL + 3.0 * MARGIN;
    let h = PANEL + 2.0 * MARGIN + 40.0;
    let mut s = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = write!(
        s,
        r#"<text x="{MARGIN}" y="18" font-size="14" font-weight="bold">{}</text>"#,
        title.replace('&', "&amp;").replace('<', "&lt;")
    );
    let scale = PANEL / extent;
    for (v, view) in VIEWS.iter().enumerate() {
        let x0 = MARGIN + v as f64 * (PANEL + MARGIN);
        let y0 = 40.0;
        let px = |p: &Vector3<f64>| -> (f64, f64) {
            (x0 + PANEL / 2.0 + (p[view.right] - centre[view.right]) * scale, y0 + PANEL / 2.0 - (p[view.up] - centre[view.up]) * scale)
        };
        let _ = write!(s, r##"<rect x="{x0}" y="{y0}" width="{PANEL}" height="{PANEL}" fill="#fafafa" stroke="#bbb"/>"##);
        let _ = write!(s, r##"<text x="{}" y="{}" fill="#555">{}</text>"##, x0 + 6.0, y0 + PANEL - 8.0, view.title);
        // a 10 cm scale bar
        let _ = write!(
            s,
            r##"<line x1="{}" x2="{}" y1="{}" y2="{}" stroke="#333" stroke-width="2"/><text x="{}" y="{}" fill="#333">10 cm</text>"##,
            x0 + PANEL - 16.0 - 0.1 * scale,
            x0 + PANEL - 16.0,
            y0 + 16.0,
            y0 + 16.0,
            x0 + PANEL - 16.0 - 0.1 * scale,
            y0 + 30.0
        );
        let _ = write!(
            s,
            r#"<clipPath id="c{v}"><rect x="{x0}" y="{y0}" width="{PANEL}" height="{PANEL}"/></clipPath><g clip-path="url(#c{v})">"#
        );
        let ellipse = |s: &mut String, e: &ShapePrimitive| {
            let r = rot(&e.pose);
            let radii = Vector3::new(e.size.x, e.size.y, e.size.z) / 2.0;
            let m = r * Matrix3::from_diagonal(&radii.component_mul(&radii)) * r.transpose();
            let m2 = Matrix2::new(m[(view.right, view.right)], m[(view.right, view.up)], m[(view.up, view.right)], m[(view.up, view.up)]);
            let eig = SymmetricEigen::new(m2);
            let (a, b) = (eig.eigenvalues[0].max(0.0).sqrt() * scale, eig.eigenvalues[1].max(0.0).sqrt() * scale);
            let axis: Vector2<f64> = eig.eigenvectors.column(0).into_owned();
            // screen y points down: the angle is measured with the up axis flipped
            let angle = (-axis.y).atan2(axis.x).to_degrees();
            let (cx, cy) = px(&at(&e.pose));
            let (fill, alpha) = colour(&e.color);
            let _ = write!(
                s,
                r#"<ellipse cx="{cx:.1}" cy="{cy:.1}" rx="{a:.2}" ry="{b:.2}" transform="rotate({angle:.2} {cx:.1} {cy:.1})" fill="{fill}" fill-opacity="{alpha:.2}" stroke="{fill}" stroke-opacity="{:.2}"/>"#,
                (alpha + 0.3).min(1.0)
            );
        };
        for e in &scene.entities {
            for c in &e.cubes {
                let r = rot(&c.pose);
                let half = Vector3::new(c.size.x, c.size.y, c.size.z) / 2.0;
                let mut pts: Vec<(f64, f64)> = (0..8)
                    .map(|k| {
                        let corner = Vector3::new(
                            if k & 1 == 0 { -half.x } else { half.x },
                            if k & 2 == 0 { -half.y } else { half.y },
                            if k & 4 == 0 { -half.z } else { half.z },
                        );
                        px(&(at(&c.pose) + r * corner))
                    })
                    .collect();
                let hull = convex_hull(&mut pts);
                let (fill, alpha) = colour(&c.color);
                let d: Vec<String> = hull.iter().map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
                let _ = write!(s, r#"<polygon points="{}" fill="{fill}" fill-opacity="{alpha:.2}"/>"#, d.join(" "));
            }
            for c in &e.cylinders {
                let r = rot(&c.pose);
                let axis = r * Vector3::z();
                let half = axis * (c.size.z / 2.0);
                let (a, b) = (px(&(at(&c.pose) - half)), px(&(at(&c.pose) + half)));
                let (col, alpha) = colour(&c.color);
                let _ = write!(
                    s,
                    r#"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{col}" stroke-opacity="{alpha:.2}" stroke-width="{:.1}" stroke-linecap="round"/>"#,
                    a.0,
                    a.1,
                    b.0,
                    b.1,
                    (c.size.x * scale).max(1.0)
                );
            }
            for sp in &e.spheres {
                ellipse(&mut s, sp);
            }
            for a in &e.arrows {
                let dir = rot(&a.pose) * Vector3::x();
                let from = at(&a.pose);
                let to = from + dir * (a.shaft_length + a.head_length);
                let ((x1, y1), (x2, y2)) = (px(&from), px(&to));
                let (col, _) = colour(&a.color);
                let (dx, dy) = (x2 - x1, y2 - y1);
                let len = (dx * dx + dy * dy).sqrt();
                let _ = write!(s, r#"<line x1="{x1:.1}" y1="{y1:.1}" x2="{x2:.1}" y2="{y2:.1}" stroke="{col}" stroke-width="3"/>"#);
                if len > 2.0 {
                    let (ux, uy) = (dx / len, dy / len);
                    let hl = (a.head_length * scale).clamp(4.0, 14.0);
                    let (bx, by) = (x2 - ux * hl, y2 - uy * hl);
                    let _ = write!(
                        s,
                        r#"<polygon points="{x2:.1},{y2:.1} {:.1},{:.1} {:.1},{:.1}" fill="{col}"/>"#,
                        bx - uy * hl * 0.45,
                        by + ux * hl * 0.45,
                        bx + uy * hl * 0.45,
                        by - ux * hl * 0.45
                    );
                }
            }
        }
        s.push_str("</g>");
    }
    s.push_str("</svg>\n");
    s
}

/// A centre and an extent (m) that hold every primitive's position, with a margin.
pub fn framing(scene: &SceneUpdate) -> ([f64; 3], f64) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    let mut add = |p: &Pose| {
        for (k, v) in [p.position.x, p.position.y, p.position.z].into_iter().enumerate() {
            lo[k] = lo[k].min(v);
            hi[k] = hi[k].max(v);
        }
    };
    for e in &scene.entities {
        e.cubes.iter().chain(&e.spheres).for_each(|s| add(&s.pose));
        e.cylinders.iter().for_each(|c| add(&c.pose));
        e.arrows.iter().for_each(|a| add(&a.pose));
    }
    if !lo[0].is_finite() {
        return ([0.0; 3], 1.0);
    }
    let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0, (lo[2] + hi[2]) / 2.0];
    let extent = (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max) + 0.5;
    (centre, extent)
}

/// The convex hull of points (Andrew's monotone chain), counter-clockwise.
fn convex_hull(pts: &mut [(f64, f64)]) -> Vec<(f64, f64)> {
    pts.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0);
    let mut hull: Vec<(f64, f64)> = Vec::with_capacity(2 * pts.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &(f64, f64)>> = if pass == 0 { Box::new(pts.iter()) } else { Box::new(pts.iter().rev()) };
        for &p in iter {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

#[cfg(test)]
mod tests {
    use super::*;
    use supple_msgs::scene::SceneEntity;
    use supple_msgs::{Point, Quaternion};

    #[test]
    fn an_ellipsoid_s_silhouette_has_its_radii_in_the_view_s_plane() {
        // radii 0.1, 0.2, 0.05 along x, y, z: from the front (x–z) 0.1 and 0.05 m
        let e = ShapePrimitive {
            pose: Pose { position: Point::default(), orientation: Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 } },
            size: supple_msgs::Vector3 { x: 0.2, y: 0.4, z: 0.1 },
            color: Color::rgba(1.0, 0.0, 0.0, 0.5),
        };
        let scene = SceneUpdate { entities: vec![SceneEntity { spheres: vec![e], ..Default::default() }], ..Default::default() };
        let svg = svg(&scene, [0.0; 3], 1.0, "t");
        let scale = PANEL / 1.0;
        let first = svg.split("<ellipse").nth(1).unwrap();
        let get = |k: &str| -> f64 { first.split(&format!(" {k}=\"")).nth(1).unwrap().split('"').next().unwrap().parse().unwrap() };
        let (rx, ry) = (get("rx"), get("ry"));
        let mut r = [rx / scale, ry / scale];
        r.sort_by(|a, b| a.partial_cmp(b).unwrap());
        assert!((r[0] - 0.05).abs() < 1e-3 && (r[1] - 0.1).abs() < 1e-3, "{r:?}");
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    }

    #[test]
    fn the_hull_of_a_square_and_its_centre_is_the_square() {
        let mut p = vec![(0.0, 0.0), (1.0, 0.0), (0.5, 0.5), (1.0, 1.0), (0.0, 1.0)];
        let h = convex_hull(&mut p);
        assert_eq!(h.len(), 4);
        assert!(!h.contains(&(0.5, 0.5)));
    }
}
