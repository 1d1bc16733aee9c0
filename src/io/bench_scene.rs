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
        w.ok_or_else(|| anyhow!("line {}: missing {what}", line + 1))?
            .parse::<f64>()
            .map_err(|_| anyhow!("line {}: {what} is not a number", line + 1))
    };
    while let Some((n, l)) = lines.next() {
        let mut w = l.split_whitespace();
        match w.next() {
            Some("LX") => s.lx = num(w.next(), n, "LX")?,
            Some("LY") => s.ly = num(w.next(), n, "LY")?,
            Some("LZ") | Some("rho") => {}
            Some("particles") => {
                let count = num(w.next(), n, "particle count")? as usize;
                for _ in 0..count {
                    let (n, v) = row(&mut lines, count, "id type radius mass x y z")?;
                    let f = |k: usize, what: &str| num(Some(v[k]), n, what);
                    let id = f(0, "id")? as usize;
                    if id != s.particles.len() {
                        bail!("line {}: particle ids must run 0, 1, 2, … (found {id})", n + 1);
                    }
                    s.particles.push(BenchParticle {
                        kind: f(1, "type")? as u8,
                        radius: f(2, "radius")?,
                        mass: f(3, "mass")?,
                        pos: [f(4, "x")?, f(5, "y")?, f(6, "z")?],
                    });
                }
            }
            Some("bonds") => {
                let count = num(w.next(), n, "bond count")? as usize;
                for _ in 0..count {
                    let (n, v) = row(&mut lines, count, "i j rest_length")?;
                    let (i, j) = (num(Some(v[0]), n, "i")? as usize, num(Some(v[1]), n, "j")? as usize);
                    if i >= s.particles.len() || j >= s.particles.len() || i == j {
                        bail!("line {}: bond {i}–{j} does not join two particles", n + 1);
                    }
                    s.bonds.push((i, j, num(Some(v[2]), n, "rest length")?));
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
    fn parses_a_small_scene() {
        let t = "# c\nLX 10\nLY 10\nLZ 3\nrho 0.5\nparticles 2\n0 1 1.0 1.0 1 1 1\n1 3 1.0 1.0 3 1 1\nbonds 1\n0 1 2.0\n";
        let s = super::parse(t).unwrap();
        assert_eq!((s.particles.len(), s.bonds.len(), s.particles[1].kind), (2, 1, 3));
        assert!(super::parse("LX 1\nparticles 1\n0 1 1\n").is_err());
    }
}
