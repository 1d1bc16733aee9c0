//! Abrasive grain shapes (§2.1, §3.1.4): clumps of 1–4 equal spheres, touching, joined by
//! unbreakable joints. The paper's grain is the plate of four (a 2×2 square).

use crate::math::Vector3;

/// Sphere centres of a grain of `n` spheres of diameter `d`, relative to its centroid, in the
/// grain's own frame: 1 a sphere, 2 a pair, 3 a triangle, 4 a 2×2 square plate.
pub fn shape(n: usize, d: f64) -> Vec<Vector3<f64>> {
    let h = 0.5 * d;
    match n {
        1 => vec![Vector3::zeros()],
        2 => vec![Vector3::new(-h, 0.0, 0.0), Vector3::new(h, 0.0, 0.0)],
        3 => {
            let r = d / 3f64.sqrt();
            (0..3)
                .map(|k| {
                    let a = 2.0 * std::f64::consts::PI * k as f64 / 3.0;
                    Vector3::new(r * a.cos(), r * a.sin(), 0.0)
                })
                .collect()
        }
        4 => vec![
            Vector3::new(-h, -h, 0.0),
            Vector3::new(h, -h, 0.0),
            Vector3::new(h, h, 0.0),
            Vector3::new(-h, h, 0.0),
        ],
        _ => panic!("grains have 1 to 4 spheres (validated in the scene)"),
    }
}

/// Pairs of touching spheres in a shape (centre distance equal to the diameter).
pub fn bonds(n: usize, d: f64) -> Vec<(usize, usize)> {
    let s = shape(n, d);
    let mut out = Vec::new();
    for a in 0..n {
        for b in a + 1..n {
            if ((s[a] - s[b]).norm() - d).abs() < 1e-9 * d {
                out.push((a, b));
            }
        }
    }
    out
}

/// Radius of the sphere that bounds a grain (centroid to the far side of a sphere).
pub fn bounding_radius(n: usize, d: f64) -> f64 {
    shape(n, d).iter().map(|c| c.norm()).fold(0.0, f64::max) + 0.5 * d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plate_of_four_has_four_edges() {
        assert_eq!(bonds(4, 2.0).len(), 4);
        assert_eq!(bonds(3, 2.0).len(), 3);
        assert_eq!(bonds(2, 4.0).len(), 1);
        assert!((bounding_radius(4, 2.0) - (2f64.sqrt() + 1.0)).abs() < 1e-12);
    }
}
