//! Reader of the shared benchmark scene (`shared/bench/scene8k.txt.gz`, gzip or plain text):
//! `#` comments; `LX`, `LY`, `LZ`, `rho`, `particles N`, then N lines
//! `id type radius mass x y z`; then `bonds M` and M lines `i j rest_length`.

use crate::error::{anyhow, bail, Context, Result};
use std::io::Read;
use std::path::Path;

/// One sphere of the benchmark scene.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchParticle {
    /// Type: 1 free, 2 driven, 3 pushed.
    pub kind: u8,
    /// Radius.
    pub radius: f64,
    /// Mass.
    pub mass: f64,
    /// Position.
    pub pos: [f64; 3],
}

/// The benchmark scene.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BenchScene {
    /// Box along x.
    pub lx: f64,
    /// Box along y.
    pub ly: f64,
    /// Spheres, by id.
    pub particles: Vec<BenchParticle>,
    /// Bonds (i, j, rest length).
    pub bonds: Vec<(usize, usize, f64)>,
}

impl BenchScene {
    /// The same scene with sphere `order[k]` renumbered `k`, and the bonds listed by their
    /// new (i, j) with i < j, as ssdem's own stages list joints.
    ///
    /// # Panics
    /// When `order` is not a permutation of the sphere ids.
    pub fn renumbered(&self, order: &[usize]) -> BenchScene {
        let mut new_id = vec![usize::MAX; self.particles.len()];
        for (k, &o) in order.iter().enumerate() {
            assert!(new_id[o] == usize::MAX, "sphere {o} listed twice");
            new_id[o] = k;
        }
        assert_eq!(order.len(), self.particles.len(), "order lists every sphere");
        let mut bonds: Vec<(usize, usize, f64)> = self
            .bonds
            .iter()
            .map(|&(i, j, r)| (new_id[i].min(new_id[j]), new_id[i].max(new_id[j]), r))
            .collect();
        bonds.sort_by_key(|&(i, j, _)| (i, j));
        BenchScene {
            lx: self.lx,
            ly: self.ly,
            particles: order.iter().map(|&o| self.particles[o].clone()).collect(),
            bonds,
        }
    }
}

impl BenchScene {
    /// The scene repeated `nx × ny` times in x and y, in a box `nx·lx × ny·ly`: the same
    /// structure at `nx·ny` times the size, so that a rate per sphere measured on it compares
    /// with the scene's own. Copy (a, b) holds the spheres `(b·nx + a)·N ..` shifted by
    /// (a·lx, b·ly). A bond whose minimum image crossed the scene's boundary joins the copy
    /// of its second sphere in the neighbouring tile, so every bond keeps its separation and
    /// rest length, and the tiled box is periodic as the scene is.
    ///
    /// # Panics
    /// When `nx` or `ny` is zero.
    pub fn tiled(&self, nx: usize, ny: usize) -> BenchScene {
        assert!(nx > 0 && ny > 0, "at least one tile along each axis");
        let n = self.particles.len();
        let first = |a: usize, b: usize| (b * nx + a) * n;
        let mut particles = Vec::with_capacity(n * nx * ny);
        for b in 0..ny {
            for a in 0..nx {
                particles.extend(self.particles.iter().map(|p| BenchParticle {
                    pos: [p.pos[0] + a as f64 * self.lx, p.pos[1] + b as f64 * self.ly, p.pos[2]],
                    ..p.clone()
                }));
            }
        }
        // the tile offset (−1, 0, +1) of the image of j nearest to i, along one axis
        let shift = |d: f64, l: f64| -> isize {
            if d > 0.5 * l {
                -1
            } else if d < -0.5 * l {
                1
            } else {
                0
            }
        };
        let wrap = |a: usize, s: isize, m: usize| (a as isize + s).rem_euclid(m as isize) as usize;
        let mut bonds = Vec::with_capacity(self.bonds.len() * nx * ny);
        for b in 0..ny {
            for a in 0..nx {
                for &(i, j, r) in &self.bonds {
                    let (pi, pj) = (&self.particles[i].pos, &self.particles[j].pos);
                    let (sx, sy) = (shift(pj[0] - pi[0], self.lx), shift(pj[1] - pi[1], self.ly));
                    bonds.push((first(a, b) + i, first(wrap(a, sx, nx), wrap(b, sy, ny)) + j, r));
                }
            }
        }
        BenchScene {
            lx: self.lx * nx as f64,
            ly: self.ly * ny as f64,
            particles,
            bonds,
        }
    }
}

/// Reads a benchmark scene file.
pub fn read(path: &Path) -> Result<BenchScene> {
    let text = read_text(path)?;
    parse(&text).map_err(|e| anyhow!("{}: {e}", path.display()))
}

/// The text of a file, plain or gzip-compressed (recognised by its magic bytes); errors name
/// the file.
pub fn read_text(path: &Path) -> Result<String> {
    let raw = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    if raw.starts_with(&[0x1f, 0x8b]) {
        let mut s = String::new();
        flate2::read::GzDecoder::new(&raw[..])
            .read_to_string(&mut s)
            .map_err(|e| anyhow!("{}: bad gzip data: {e}", path.display()))?;
        Ok(s)
    } else {
        String::from_utf8(raw).map_err(|_| anyhow!("{}: not a text file (not UTF-8)", path.display()))
    }
}

/// The next data line of a section of `count` rows, split into exactly as many fields as
/// `layout` names (its line index and fields).
fn row<'a>(lines: &mut impl Iterator<Item = (usize, &'a str)>, count: usize, layout: &str) -> Result<(usize, Vec<&'a str>)> {
    let (n, l) = lines.next().ok_or_else(|| anyhow!("expected {count} lines `{layout}`"))?;
    let v: Vec<&str> = l.split_whitespace().collect();
    if v.len() != layout.split_whitespace().count() {
        bail!("line {}: expected `{layout}`", n + 1);
    }
    Ok((n, v))
}

/// Parses the text of a benchmark scene.
pub fn parse(text: &str) -> Result<BenchScene> {
    let mut s = BenchScene::default();
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let num = |w: Option<&str>, line: usize, what: &str| -> Result<f64> {
        let x = w
            .ok_or_else(|| anyhow!("line {}: missing {what}", line + 1))?
            .parse::<f64>()
            .map_err(|_| anyhow!("line {}: {what} is not a number", line + 1))?;
        if !x.is_finite() {
            bail!("line {}: {what} = {x}: expected a finite number", line + 1);
        }
        Ok(x)
    };
    let positive = |w: Option<&str>, line: usize, what: &str| -> Result<f64> {
        let x = num(w, line, what)?;
        if x <= 0.0 {
            bail!("line {}: {what} = {x}: expected a value > 0", line + 1);
        }
        Ok(x)
    };
    let int = |w: Option<&str>, line: usize, what: &str| -> Result<usize> {
        w.ok_or_else(|| anyhow!("line {}: missing {what}", line + 1))?
            .parse::<usize>()
            .map_err(|_| anyhow!("line {}: {what}: expected a whole number ≥ 0", line + 1))
    };
    while let Some((n, l)) = lines.next() {
        let mut w = l.split_whitespace();
        match w.next() {
            Some("LX") => s.lx = positive(w.next(), n, "LX")?,
            Some("LY") => s.ly = positive(w.next(), n, "LY")?,
            Some("LZ") | Some("rho") => {}
            Some("particles") => {
                let count = int(w.next(), n, "particle count")?;
                for _ in 0..count {
                    let (n, v) = row(&mut lines, count, "id type radius mass x y z")?;
                    let f = |k: usize, what: &str| num(Some(v[k]), n, what);
                    let id = int(Some(v[0]), n, "id")?;
                    if id != s.particles.len() {
                        bail!("line {}: particle ids must run 0, 1, 2, … (found {id})", n + 1);
                    }
                    let kind = int(Some(v[1]), n, "type")?;
                    if !(1..=3).contains(&kind) {
                        bail!("line {}: type {kind}: expected 1 (free), 2 (driven) or 3 (pushed)", n + 1);
                    }
                    s.particles.push(BenchParticle {
                        kind: kind as u8,
                        radius: positive(Some(v[2]), n, "radius")?,
                        mass: positive(Some(v[3]), n, "mass")?,
                        pos: [f(4, "x")?, f(5, "y")?, f(6, "z")?],
                    });
                }
            }
            Some("bonds") => {
                let count = int(w.next(), n, "bond count")?;
                for _ in 0..count {
                    let (n, v) = row(&mut lines, count, "i j rest_length")?;
                    let (i, j) = (int(Some(v[0]), n, "i")?, int(Some(v[1]), n, "j")?);
                    if i >= s.particles.len() || j >= s.particles.len() || i == j {
                        bail!("line {}: bond {i}–{j} does not join two particles", n + 1);
                    }
                    s.bonds.push((i, j, positive(Some(v[2]), n, "rest length")?));
                }
            }
            Some(other) => bail!("line {}: unknown keyword {other:?}", n + 1),
            None => {}
        }
    }
    if s.lx <= 0.0 || s.ly <= 0.0 || s.particles.is_empty() {
        bail!("expected LX, LY > 0 and a particles section");
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_tiled_scene_keeps_every_bond_across_the_tiles() {
        use super::{BenchParticle, BenchScene};
        use crate::math::separation;
        // a periodic strip whose bonds cross both boundaries
        let (lx, ly) = (10.0, 6.0);
        let sphere = |x: f64, y: f64| BenchParticle {
            kind: 1,
            radius: 0.5,
            mass: 1.0,
            pos: [x, y, 1.0],
        };
        let scene = BenchScene {
            lx,
            ly,
            particles: vec![
                sphere(0.2, 3.0),
                sphere(9.4, 3.0),
                sphere(4.0, 0.3),
                sphere(4.0, 5.5),
                sphere(4.9, 3.0),
            ],
            bonds: vec![(0, 1, 0.8), (2, 3, 0.8), (1, 0, 0.8), (0, 4, 4.7)],
        };
        let t = scene.tiled(3, 2);
        assert_eq!((t.lx, t.ly), (30.0, 12.0));
        assert_eq!((t.particles.len(), t.bonds.len()), (30, 24));
        let mut degree = vec![0; t.particles.len()];
        for (k, &(i, j, r)) in t.bonds.iter().enumerate() {
            let (oi, oj, or) = scene.bonds[k % scene.bonds.len()];
            let want = separation(&scene.particles[oi].pos, &scene.particles[oj].pos, lx, ly);
            let got = separation(&t.particles[i].pos, &t.particles[j].pos, t.lx, t.ly);
            assert!((got - want).norm() < 1e-12, "bond {k}: {got:?} against {want:?}");
            assert_eq!((i % 5, j % 5, r), (oi, oj, or));
            degree[i] += 1;
            degree[j] += 1;
        }
        // every copy of a sphere has the original's bonds
        for (k, d) in degree.iter().enumerate() {
            let original = scene.bonds.iter().filter(|&&(i, j, _)| i == k % 5 || j == k % 5).count()
                + scene.bonds.iter().filter(|&&(i, j, _)| i == k % 5 && j == k % 5).count();
            assert_eq!(*d, original, "sphere {k}");
        }
        assert_eq!(scene.tiled(1, 1), scene);
    }

    #[test]
    fn parses_a_small_scene() {
        let t = "# c\nLX 10\nLY 10\nLZ 3\nrho 0.5\nparticles 2\n0 1 1.0 1.0 1 1 1\n1 3 1.0 1.0 3 1 1\nbonds 1\n0 1 2.0\n";
        let s = super::parse(t).unwrap();
        assert_eq!((s.particles.len(), s.bonds.len(), s.particles[1].kind), (2, 1, 3));
        assert!(super::parse("LX 1\nparticles 1\n0 1 1\n").is_err());
        // each bad value is named with its line and what was expected
        for (bad, want) in [
            (t.replace("LX 10", "LX NaN"), "line 2: LX = NaN: expected a finite number"),
            (t.replace("LY 10", "LY 0"), "line 3: LY = 0: expected a value > 0"),
            (
                t.replace("1 3 1.0", "1 4 1.0"),
                "line 8: type 4: expected 1 (free), 2 (driven) or 3 (pushed)",
            ),
            (
                t.replace("0 1 1.0 1.0", "0 1 -1.0 1.0"),
                "line 7: radius = -1: expected a value > 0",
            ),
            (
                t.replace("0 1 1.0 1.0", "0 1 1.0 inf"),
                "line 7: mass = inf: expected a finite number",
            ),
            (t.replace("0 1 2.0", "0 1.5 2.0"), "line 10: j: expected a whole number"),
            (t.replace("0 1 2.0", "0 1 0"), "line 10: rest length = 0: expected a value > 0"),
        ] {
            let e = super::parse(&bad).unwrap_err().to_string();
            assert!(e.contains(want), "{e}");
        }
    }
}
