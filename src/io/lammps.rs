//! Reader and writer of LAMMPS data files (the `read_data` format,
//! <https://docs.lammps.org/read_data.html>) for the two sphere styles this crate maps onto:
//! `atom_style sphere` (free spheres) and `atom_style bpm/sphere` (bonded spheres).
//!
//! Layout read: the first line is the title (never data); `#` starts a comment anywhere in a
//! line, except that the comment of the `Atoms` header names the style (`Atoms # sphere`,
//! `Atoms # bpm/sphere`). The header (before the first section keyword) holds `N atoms`,
//! `N bonds`, `N atom types`, `N bond types`, `lo hi xlo xhi` (likewise `y`, `z`; an axis left
//! out is LAMMPS's default `-0.5 0.5`) and, ignored, the other LAMMPS counts (`angles`,
//! `dihedrals`, `impropers`, `ellipsoids`, `lines`, `triangles`, `bodies`, `… types`,
//! `extra … per atom`) and a zero tilt `0 0 0 xy xz yz` (a nonzero tilt is an error: triclinic
//! boxes are not supported). Then sections, each running until the next section keyword:
//! - `Atoms`, rows `atom-ID atom-type diameter density x y z` (sphere) or
//!   `atom-ID molecule-ID atom-type diameter density x y z` (bpm/sphere), each optionally
//!   followed by the image flags `ix iy iz`; without a style hint the style follows from the
//!   field count of the first row;
//! - `Velocities`, rows `atom-ID vx vy vz wx wy wz` (atoms left out keep zeros);
//! - `Bonds`, rows `bond-ID bond-type atom1 atom2` (bpm/sphere only, as in LAMMPS);
//! - every other LAMMPS section (`Masses`, `Pair Coeffs`, `Bond Coeffs`, `Angles`, type
//!   labels, …) is skipped.
//!
//! Every failure is one line naming the line number and what was expected, e.g.
//! `line 12: Atoms: expected 7 fields "atom-ID atom-type diameter density x y z" (or 10 with
//! image flags "ix iy iz") for atom style sphere (from the hint on line 10), found 5`; [`read`]
//! prefixes the file name. No input makes the parser panic.

use crate::error::{anyhow, bail, Result};
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::Path;

/// The LAMMPS atom style of a data file's `Atoms` section.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum AtomStyle {
    /// `atom_style sphere`: rows `atom-ID atom-type diameter density x y z`; no bonds.
    #[default]
    Sphere,
    /// `atom_style bpm/sphere`: rows `atom-ID molecule-ID atom-type diameter density x y z`;
    /// bonds allowed.
    BpmSphere,
}

impl AtomStyle {
    /// The style's LAMMPS name, as in `atom_style` and in the `Atoms # …` hint.
    pub fn name(self) -> &'static str {
        match self {
            AtomStyle::Sphere => "sphere",
            AtomStyle::BpmSphere => "bpm/sphere",
        }
    }

    /// The columns of an `Atoms` row, without the image flags.
    fn layout(self) -> &'static str {
        match self {
            AtomStyle::Sphere => "atom-ID atom-type diameter density x y z",
            AtomStyle::BpmSphere => "atom-ID molecule-ID atom-type diameter density x y z",
        }
    }

    /// The number of columns of an `Atoms` row, without the image flags.
    fn columns(self) -> usize {
        match self {
            AtomStyle::Sphere => 7,
            AtomStyle::BpmSphere => 8,
        }
    }
}

/// One row of the `Atoms` section, with its `Velocities` row (zeros when it has none).
#[derive(Clone, Debug, PartialEq)]
pub struct LammpsAtom {
    /// Atom ID (> 0).
    pub id: u64,
    /// Atom type, in `1..=atom_types`.
    pub kind: u32,
    /// Molecule ID (bpm/sphere; 0 for an atom in no molecule; not written, and read as 0, for sphere).
    pub molecule: u64,
    /// Diameter (> 0).
    pub diameter: f64,
    /// Density (> 0); the mass is [`LammpsAtom::mass`].
    pub density: f64,
    /// Position.
    pub pos: [f64; 3],
    /// Image flags: the periodic images crossed (zeros when the file has none).
    pub image: [i32; 3],
    /// Velocity.
    pub vel: [f64; 3],
    /// Angular velocity.
    pub omega: [f64; 3],
}

impl LammpsAtom {
    /// The mass LAMMPS gives the sphere: `density · π · diameter³ / 6` (a ball of that
    /// diameter and density; the inverse is [`density_for_mass`]).
    pub fn mass(&self) -> f64 {
        self.density * PI * self.diameter.powi(3) / 6.0
    }
}

/// The density that gives a sphere of `diameter` the `mass`: `6 · mass / (π · diameter³)`,
/// the inverse of [`LammpsAtom::mass`] (LAMMPS data files give density, not mass, per sphere).
pub fn density_for_mass(diameter: f64, mass: f64) -> f64 {
    6.0 * mass / (PI * diameter.powi(3))
}

/// One row of the `Bonds` section.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct LammpsBond {
    /// Bond ID (> 0).
    pub id: u64,
    /// Bond type, in `1..=bond_types`.
    pub kind: u32,
    /// First atom, by atom ID.
    pub i: u64,
    /// Second atom, by atom ID (≠ `i`).
    pub j: u64,
}

/// The content of a LAMMPS data file, as far as this crate uses it.
#[derive(Clone, Debug, PartialEq)]
pub struct LammpsData {
    /// The first line of the file, trimmed.
    pub title: String,
    /// The atom style of the `Atoms` section.
    pub style: AtomStyle,
    /// Lower box bounds `xlo ylo zlo`.
    pub lo: [f64; 3],
    /// Upper box bounds `xhi yhi zhi`.
    pub hi: [f64; 3],
    /// Number of atom types (header `atom types`).
    pub atom_types: u32,
    /// Number of bond types (header `bond types`).
    pub bond_types: u32,
    /// Atoms, sorted by ID.
    pub atoms: Vec<LammpsAtom>,
    /// Bonds, in file order.
    pub bonds: Vec<LammpsBond>,
}

/// Reads a LAMMPS data file (plain or gzip text); errors name the file.
pub fn read(path: &Path) -> Result<LammpsData> {
    let text = super::bench_scene::read_text(path)?;
    parse(&text).map_err(|e| anyhow!("{}: {e}", path.display()))
}

/// Every section keyword of LAMMPS's `read_data`.
const SECTIONS: &[&str] = &[
    "Atoms",
    "Velocities",
    "Ellipsoids",
    "Lines",
    "Triangles",
    "Bodies",
    "Bonds",
    "Angles",
    "Dihedrals",
    "Impropers",
    "Masses",
    "Pair Coeffs",
    "PairIJ Coeffs",
    "Bond Coeffs",
    "Angle Coeffs",
    "Dihedral Coeffs",
    "Improper Coeffs",
    "BondBond Coeffs",
    "BondAngle Coeffs",
    "MiddleBondTorsion Coeffs",
    "EndBondTorsion Coeffs",
    "AngleTorsion Coeffs",
    "AngleAngleTorsion Coeffs",
    "BondBond13 Coeffs",
    "AngleAngle Coeffs",
    "Atom Type Labels",
    "Bond Type Labels",
    "Angle Type Labels",
    "Dihedral Type Labels",
    "Improper Type Labels",
];

/// Header counts that are read (so they must be integers) and otherwise ignored.
const IGNORED_COUNTS: &[&str] = &[
    "angles",
    "dihedrals",
    "impropers",
    "ellipsoids",
    "lines",
    "triangles",
    "bodies",
    "angle types",
    "dihedral types",
    "improper types",
    "extra bond per atom",
    "extra angle per atom",
    "extra dihedral per atom",
    "extra improper per atom",
    "extra special per atom",
];

/// The layout of a `Velocities` row.
const VELOCITIES: &str = "atom-ID vx vy vz wx wy wz";
/// The layout of a `Bonds` row.
const BONDS: &str = "bond-ID bond-type atom1 atom2";

/// The section a body line belongs to.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Section {
    Atoms,
    Velocities,
    Bonds,
    Skipped,
}

/// The header values read so far, each with the line that gave it.
#[derive(Default)]
struct Header {
    atoms: Option<(usize, u64)>,
    bonds: Option<(usize, u64)>,
    atom_types: Option<(usize, u32)>,
    bond_types: Option<(usize, u32)>,
    bounds: [Option<(usize, f64, f64)>; 3],
}

/// A token as quoted in an error message (cut short if long).
fn shown(tok: &str) -> String {
    let mut s: String = tok.chars().take(40).collect();
    if s.len() < tok.len() {
        s.push('…');
    }
    format!("{s:?}")
}

/// Parses an integer field.
fn int<T: std::str::FromStr>(tok: &str, n: usize, what: &str, expected: &str) -> Result<T> {
    tok.parse()
        .map_err(|_| anyhow!("line {n}: {what}: expected {expected}, found {}", shown(tok)))
}

/// Parses a real field, which must be finite.
fn real(tok: &str, n: usize, what: &str) -> Result<f64> {
    match tok.parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => bail!("line {n}: {what}: expected a finite number, found {}", shown(tok)),
    }
}

/// Stores a header value, refusing a second line for the same keyword.
fn set<T>(slot: &mut Option<(usize, T)>, n: usize, keyword: &str, value: T) -> Result<()> {
    if let Some((first, _)) = slot {
        bail!("line {n}: second \"{keyword}\" header line (the first is line {first})");
    }
    *slot = Some((n, value));
    Ok(())
}

/// Reads one header line (`w`: its fields, comment stripped, at least one).
fn header_line(h: &mut Header, n: usize, w: &[&str]) -> Result<()> {
    const COUNT: &str = "a non-negative integer";
    let keyword = w[1..].join(" ");
    match keyword.as_str() {
        "atoms" => return set(&mut h.atoms, n, "atoms", int(w[0], n, "atoms", COUNT)?),
        "bonds" => return set(&mut h.bonds, n, "bonds", int(w[0], n, "bonds", COUNT)?),
        "atom types" => return set(&mut h.atom_types, n, "atom types", int(w[0], n, "atom types", COUNT)?),
        "bond types" => return set(&mut h.bond_types, n, "bond types", int(w[0], n, "bond types", COUNT)?),
        k if IGNORED_COUNTS.contains(&k) => return int::<u64>(w[0], n, k, COUNT).map(|_| ()),
        _ => {}
    }
    if let [lo, hi, a, b] = w {
        for (axis, (klo, khi)) in [("xlo", "xhi"), ("ylo", "yhi"), ("zlo", "zhi")].into_iter().enumerate() {
            if *a == klo && *b == khi {
                let what = format!("{klo} {khi}");
                let (lo, hi) = (real(lo, n, &what)?, real(hi, n, &what)?);
                if let Some((first, _, _)) = h.bounds[axis] {
                    bail!("line {n}: second \"{what}\" header line (the first is line {first})");
                }
                h.bounds[axis] = Some((n, lo, hi));
                return Ok(());
            }
        }
    }
    if let [xy, xz, yz, "xy", "xz", "yz"] = w {
        let tilt = [real(xy, n, "xy xz yz")?, real(xz, n, "xy xz yz")?, real(yz, n, "xy xz yz")?];
        if tilt.iter().any(|&t| t != 0.0) {
            bail!("line {n}: xy xz yz: triclinic boxes are not supported (expected tilts 0 0 0, found {xy} {xz} {yz})");
        }
        return Ok(());
    }
    if matches!(w.last(), Some(&("avec" | "bvec" | "cvec"))) || w.ends_with(&["abc", "origin"]) {
        bail!("line {n}: general triclinic boxes (\"avec\", \"bvec\", \"cvec\", \"abc origin\") are not supported");
    }
    bail!(
        "line {n}: expected a header line (\"N atoms\", \"N bonds\", \"N atom types\", \"N bond types\", \"lo hi xlo xhi\", …) \
         or a section keyword (Atoms, Velocities, Bonds, Masses, …), found {}",
        shown(&w.join(" "))
    )
}

/// The atom style named by the comment of an `Atoms` header line, if any.
fn style_hint(comment: &str, n: usize) -> Result<Option<AtomStyle>> {
    match comment.split_whitespace().next() {
        None => Ok(None),
        Some("sphere") => Ok(Some(AtomStyle::Sphere)),
        Some("bpm/sphere") => Ok(Some(AtomStyle::BpmSphere)),
        Some(other) => bail!(
            "line {n}: Atoms: atom style {} is not supported (expected \"sphere\" or \"bpm/sphere\")",
            shown(other)
        ),
    }
}

/// The atom style of the `Atoms` section and where it came from.
struct Style {
    style: AtomStyle,
    source: String,
}

/// Reads one `Atoms` row, fixing the style from its field count if no hint or row did before.
fn atom_row(w: &[&str], n: usize, style: &mut Option<Style>, atom_types: u32) -> Result<LammpsAtom> {
    let s = match style {
        Some(s) => s,
        None => {
            let inferred = match w.len() {
                7 | 10 => AtomStyle::Sphere,
                8 | 11 => AtomStyle::BpmSphere,
                k => bail!(
                    "line {n}: Atoms: expected 7 fields \"{}\" (atom style sphere) or 8 fields \"{}\" (atom style bpm/sphere), \
                     each optionally followed by 3 image flags \"ix iy iz\", found {k}",
                    AtomStyle::Sphere.layout(),
                    AtomStyle::BpmSphere.layout()
                ),
            };
            style.insert(Style {
                style: inferred,
                source: format!("inferred from line {n}"),
            })
        }
    };
    let columns = s.style.columns();
    if w.len() != columns && w.len() != columns + 3 {
        bail!(
            "line {n}: Atoms: expected {columns} fields \"{}\" (or {} with image flags \"ix iy iz\") for atom style {} ({}), found {}",
            s.style.layout(),
            columns + 3,
            s.style.name(),
            s.source,
            w.len()
        );
    }
    const POSITIVE: &str = "a positive integer";
    let id: u64 = int(w[0], n, "Atoms: atom-ID", POSITIVE)?;
    if id == 0 {
        bail!("line {n}: Atoms: atom-ID: expected a positive integer, found 0");
    }
    let (molecule, rest) = match s.style {
        AtomStyle::Sphere => (0, &w[1..]),
        AtomStyle::BpmSphere => (int(w[1], n, "Atoms: molecule-ID", "a non-negative integer")?, &w[2..]),
    };
    let kind: u32 = int(rest[0], n, "Atoms: atom-type", POSITIVE)?;
    if kind == 0 || kind > atom_types {
        bail!("line {n}: Atoms: atom-type: expected 1 to {atom_types} (header \"atom types\"), found {kind}");
    }
    let diameter = real(rest[1], n, "Atoms: diameter")?;
    if diameter <= 0.0 {
        bail!("line {n}: Atoms: diameter: expected a number > 0, found {}", shown(rest[1]));
    }
    let density = real(rest[2], n, "Atoms: density")?;
    if density <= 0.0 {
        bail!("line {n}: Atoms: density: expected a number > 0, found {}", shown(rest[2]));
    }
    let pos = [
        real(rest[3], n, "Atoms: x")?,
        real(rest[4], n, "Atoms: y")?,
        real(rest[5], n, "Atoms: z")?,
    ];
    let mut image = [0; 3];
    if rest.len() == 9 {
        for (k, what) in ["Atoms: ix", "Atoms: iy", "Atoms: iz"].into_iter().enumerate() {
            image[k] = int(rest[6 + k], n, what, "an integer")?;
        }
    }
    Ok(LammpsAtom {
        id,
        kind,
        molecule,
        diameter,
        density,
        pos,
        image,
        vel: [0.0; 3],
        omega: [0.0; 3],
    })
}

/// One `Velocities` row: atom ID, velocity, angular velocity.
type VelocityRow = (u64, [f64; 3], [f64; 3]);

/// Reads one `Velocities` row.
fn velocity_row(w: &[&str], n: usize) -> Result<VelocityRow> {
    if w.len() != 7 {
        bail!("line {n}: Velocities: expected 7 fields \"{VELOCITIES}\", found {}", w.len());
    }
    let id = int(w[0], n, "Velocities: atom-ID", "a positive integer")?;
    let names = ["vx", "vy", "vz", "wx", "wy", "wz"];
    let mut v = [0.0; 6];
    for k in 0..6 {
        v[k] = real(w[1 + k], n, &format!("Velocities: {}", names[k]))?;
    }
    Ok((id, [v[0], v[1], v[2]], [v[3], v[4], v[5]]))
}

/// Reads one `Bonds` row.
fn bond_row(w: &[&str], n: usize, bond_types: u32) -> Result<LammpsBond> {
    if w.len() != 4 {
        bail!("line {n}: Bonds: expected 4 fields \"{BONDS}\", found {}", w.len());
    }
    const POSITIVE: &str = "a positive integer";
    let id: u64 = int(w[0], n, "Bonds: bond-ID", POSITIVE)?;
    if id == 0 {
        bail!("line {n}: Bonds: bond-ID: expected a positive integer, found 0");
    }
    let kind: u32 = int(w[1], n, "Bonds: bond-type", POSITIVE)?;
    if kind == 0 || kind > bond_types {
        bail!("line {n}: Bonds: bond-type: expected 1 to {bond_types} (header \"bond types\"), found {kind}");
    }
    let i = int(w[2], n, "Bonds: atom1", POSITIVE)?;
    let j = int(w[3], n, "Bonds: atom2", POSITIVE)?;
    if i == j {
        bail!("line {n}: Bonds: expected two different atoms, found atom {i} bonded to itself");
    }
    Ok(LammpsBond { id, kind, i, j })
}

/// Checks a header count against the rows of its section.
fn check_count(declared: Option<(usize, u64)>, rows: usize, keyword: &str, section: &str, at: Option<usize>) -> Result<()> {
    match (declared, at) {
        (Some((n, k)), None) if k > 0 => bail!("line {n}: header declares {k} {keyword}, but there is no {section} section"),
        (Some((n, k)), Some(_)) if k != rows as u64 => {
            bail!("line {n}: header declares {k} {keyword}, but the {section} section has {rows} rows")
        }
        (None, Some(s)) if rows > 0 => bail!("line {s}: {section} section has {rows} rows, but the header has no \"N {keyword}\" line"),
        _ => Ok(()),
    }
}

/// Parses the text of a LAMMPS data file; errors name the line (not the file).
pub fn parse(text: &str) -> Result<LammpsData> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text.lines().enumerate().map(|(k, l)| (k + 1, l));
    let Some((_, title)) = lines.next() else {
        bail!("line 1: expected a title line, found an empty file");
    };
    let mut h = Header::default();
    let mut section: Option<Section> = None;
    // The line of each parsed section's keyword.
    let (mut atoms_at, mut velocities_at, mut bonds_at) = (None, None, None);
    let mut style: Option<Style> = None;
    let mut atoms: Vec<(usize, LammpsAtom)> = Vec::new();
    let mut velocities: Vec<(usize, VelocityRow)> = Vec::new();
    let mut bonds: Vec<(usize, LammpsBond)> = Vec::new();
    for (n, line) in lines {
        let (data, comment) = line.split_once('#').unwrap_or((line, ""));
        let w: Vec<&str> = data.split_whitespace().collect();
        if w.is_empty() {
            continue;
        }
        let keyword = if w[0].starts_with(|c: char| c.is_ascii_uppercase()) {
            w.join(" ")
        } else {
            String::new()
        };
        if SECTIONS.contains(&keyword.as_str()) {
            let (kind, at) = match keyword.as_str() {
                "Atoms" => (Section::Atoms, &mut atoms_at),
                "Velocities" => (Section::Velocities, &mut velocities_at),
                "Bonds" => (Section::Bonds, &mut bonds_at),
                _ => {
                    section = Some(Section::Skipped);
                    continue;
                }
            };
            if let Some(first) = at {
                bail!("line {n}: second {keyword} section (the first is line {first})");
            }
            *at = Some(n);
            if kind == Section::Atoms {
                if let Some(hint) = style_hint(comment, n)? {
                    style = Some(Style {
                        style: hint,
                        source: format!("from the hint on line {n}"),
                    });
                }
            }
            section = Some(kind);
            continue;
        }
        let in_section = |name: &str, layout: &str| -> Result<()> {
            if w[0].starts_with(|c: char| c.is_ascii_alphabetic()) {
                bail!(
                    "line {n}: {name}: expected a row \"{layout}\" or a section keyword, found {}",
                    shown(&w.join(" "))
                );
            }
            Ok(())
        };
        match section {
            None => header_line(&mut h, n, &w)?,
            Some(Section::Atoms) => {
                in_section("Atoms", style.as_ref().map_or("atom-ID …", |s| s.style.layout()))?;
                let atom_types = h.atom_types.map_or(0, |t| t.1);
                atoms.push((n, atom_row(&w, n, &mut style, atom_types)?));
            }
            Some(Section::Velocities) => {
                in_section("Velocities", VELOCITIES)?;
                velocities.push((n, velocity_row(&w, n)?));
            }
            Some(Section::Bonds) => {
                in_section("Bonds", BONDS)?;
                bonds.push((n, bond_row(&w, n, h.bond_types.map_or(0, |t| t.1))?));
            }
            Some(Section::Skipped) => {}
        }
    }

    let style = style.map_or(AtomStyle::Sphere, |s| s.style);
    if style == AtomStyle::Sphere {
        for (slot, keyword) in [(h.bonds, "bonds"), (h.bond_types.map(|(n, k)| (n, k as u64)), "bond types")] {
            if let Some((n, k)) = slot.filter(|s| s.1 > 0) {
                bail!("line {n}: header declares {k} {keyword}, but atom style sphere allows no bonds (use bpm/sphere)");
            }
        }
        if let Some(n) = bonds_at.filter(|_| !bonds.is_empty()) {
            bail!("line {n}: Bonds: atom style sphere allows no bonds (use bpm/sphere)");
        }
    }
    check_count(h.atoms, atoms.len(), "atoms", "Atoms", atoms_at)?;
    check_count(h.bonds, bonds.len(), "bonds", "Bonds", bonds_at)?;

    let mut lo = [-0.5; 3];
    let mut hi = [0.5; 3];
    for (axis, name) in ["x", "y", "z"].into_iter().enumerate() {
        if let Some((n, l, u)) = h.bounds[axis] {
            if l >= u {
                bail!("line {n}: {name}lo {name}hi: expected {name}lo < {name}hi, found {l} {u}");
            }
            (lo[axis], hi[axis]) = (l, u);
        }
    }

    atoms.sort_by_key(|(_, a)| a.id);
    for pair in atoms.windows(2) {
        if pair[0].1.id == pair[1].1.id {
            let (first, n) = (pair[0].0.min(pair[1].0), pair[0].0.max(pair[1].0));
            bail!("line {n}: Atoms: duplicate atom-ID {} (also on line {first})", pair[0].1.id);
        }
    }
    let index = |id: u64, n: usize, what: &str| -> Result<usize> {
        atoms
            .binary_search_by_key(&id, |(_, a)| a.id)
            .map_err(|_| anyhow!("line {n}: {what}: atom-ID {id} is not in the Atoms section"))
    };
    let mut velocity_line = vec![0usize; atoms.len()];
    let mut found = Vec::with_capacity(velocities.len());
    for &(n, (id, _, _)) in &velocities {
        let k = index(id, n, "Velocities")?;
        if velocity_line[k] != 0 {
            bail!("line {n}: Velocities: duplicate atom-ID {id} (also on line {})", velocity_line[k]);
        }
        velocity_line[k] = n;
        found.push(k);
    }
    for &(n, b) in &bonds {
        index(b.i, n, "Bonds: atom1")?;
        index(b.j, n, "Bonds: atom2")?;
    }
    let mut bond_ids: Vec<(u64, usize)> = bonds.iter().map(|&(n, b)| (b.id, n)).collect();
    bond_ids.sort_unstable();
    for pair in bond_ids.windows(2) {
        if pair[0].0 == pair[1].0 {
            bail!(
                "line {}: Bonds: duplicate bond-ID {} (also on line {})",
                pair[1].1,
                pair[0].0,
                pair[0].1
            );
        }
    }

    for (&k, &(_, (_, v, w))) in found.iter().zip(&velocities) {
        atoms[k].1.vel = v;
        atoms[k].1.omega = w;
    }

    Ok(LammpsData {
        title: title.trim().to_string(),
        style,
        lo,
        hi,
        atom_types: h.atom_types.map_or(0, |t| t.1),
        bond_types: h.bond_types.map_or(0, |t| t.1),
        atoms: atoms.into_iter().map(|(_, a)| a).collect(),
        bonds: bonds.into_iter().map(|(_, b)| b).collect(),
    })
}

/// Writes `data` as a LAMMPS data file: the title (one line), the header counts, the box, then
/// `Atoms # sphere` or `Atoms # bpm/sphere` (with image flags), `Velocities` and `Bonds` (when
/// there are any), each header followed by a blank line. Reals are written in Rust's shortest
/// round-trip form, so [`parse`] of the result gives `data` back exactly (atoms sorted by ID,
/// the title trimmed). `bonds` and `bond types` are left out for atom style sphere when zero
/// (LAMMPS refuses them there). The values are not checked: data [`parse`] would refuse
/// (non-finite numbers, sphere style with bonds, …) gives a file it refuses too.
pub fn write(data: &LammpsData) -> String {
    let mut s = String::new();
    let bpm = data.style == AtomStyle::BpmSphere;
    let title = data.title.replace(['\r', '\n'], " ");
    // Writing to a String cannot fail.
    let _ = writeln!(s, "{}\n", title.trim());
    let _ = writeln!(s, "{} atoms", data.atoms.len());
    if bpm || !data.bonds.is_empty() {
        let _ = writeln!(s, "{} bonds", data.bonds.len());
    }
    let _ = writeln!(s, "{} atom types", data.atom_types);
    if bpm || data.bond_types > 0 {
        let _ = writeln!(s, "{} bond types", data.bond_types);
    }
    s.push('\n');
    for (axis, name) in ["x", "y", "z"].into_iter().enumerate() {
        let _ = writeln!(s, "{:?} {:?} {name}lo {name}hi", data.lo[axis], data.hi[axis]);
    }
    let _ = writeln!(s, "\nAtoms # {}\n", data.style.name());
    for a in &data.atoms {
        if bpm {
            let _ = write!(s, "{} {} ", a.id, a.molecule);
        } else {
            let _ = write!(s, "{} ", a.id);
        }
        let [x, y, z] = a.pos;
        let [ix, iy, iz] = a.image;
        let _ = writeln!(s, "{} {:?} {:?} {x:?} {y:?} {z:?} {ix} {iy} {iz}", a.kind, a.diameter, a.density);
    }
    if !data.atoms.is_empty() {
        s.push_str("\nVelocities\n\n");
        for a in &data.atoms {
            let ([vx, vy, vz], [wx, wy, wz]) = (a.vel, a.omega);
            let _ = writeln!(s, "{} {vx:?} {vy:?} {vz:?} {wx:?} {wy:?} {wz:?}", a.id);
        }
    }
    if !data.bonds.is_empty() {
        s.push_str("\nBonds\n\n");
        for b in &data.bonds {
            let _ = writeln!(s, "{} {} {} {}", b.id, b.kind, b.i, b.j);
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sphere-style file: comments everywhere, image flags, sections to skip, velocities.
    const SPHERE: &str = "\
LAMMPS data file # the title keeps its hash
# a comment line

3 atoms # three spheres
2 atom types
0 0 0 xy xz yz
0 ellipsoids
0.0 10.0 xlo xhi
-1 1 ylo yhi   # comment
-2.5e0 2.5 zlo zhi

Masses

1 2.2
2 3.3 # type 2

Bond Coeffs # harmonic
1 100.0 1.5

Atoms # sphere

3 2 0.5 2200 9.5 0.25 -1 1 0 -1
1 1 1.0 2.2e3 0.5 0.5 0.5 0 0 0 # first
2 1 1.0 2200.0 1.5 -0.5 2 0 -2 7

Velocities
1 0.1 0.2 0.3 1 2 3
3 -1e-3 0 0 0 0 -4.5
";

    #[test]
    fn parses_a_sphere_file_field_by_field() {
        let d = parse(SPHERE).unwrap();
        assert_eq!(d.title, "LAMMPS data file # the title keeps its hash");
        assert_eq!(d.style, AtomStyle::Sphere);
        assert_eq!((d.lo, d.hi), ([0.0, -1.0, -2.5], [10.0, 1.0, 2.5]));
        assert_eq!((d.atom_types, d.bond_types), (2, 0));
        assert!(d.bonds.is_empty());
        let ids: Vec<u64> = d.atoms.iter().map(|a| a.id).collect();
        assert_eq!(ids, [1, 2, 3]);
        let a = &d.atoms[0];
        assert_eq!((a.kind, a.molecule, a.diameter, a.density), (1, 0, 1.0, 2200.0));
        assert_eq!(
            (a.pos, a.image, a.vel, a.omega),
            ([0.5; 3], [0; 3], [0.1, 0.2, 0.3], [1.0, 2.0, 3.0])
        );
        let b = &d.atoms[1];
        assert_eq!((b.pos, b.image, b.vel, b.omega), ([1.5, -0.5, 2.0], [0, -2, 7], [0.0; 3], [0.0; 3]));
        let c = &d.atoms[2];
        assert_eq!((c.kind, c.diameter, c.pos, c.image), (2, 0.5, [9.5, 0.25, -1.0], [1, 0, -1]));
        assert_eq!((c.vel, c.omega), ([-1e-3, 0.0, 0.0], [0.0, 0.0, -4.5]));
        // Mass of a ball.
        assert!((a.mass() - 2200.0 * PI / 6.0).abs() < 1e-9);
        assert!((density_for_mass(0.5, c.mass()) - 2200.0).abs() < 1e-9);
    }

    /// A bpm/sphere file with bonds, no blank line after the section headers, CRLF endings.
    const BPM: &str = "bonded\r\n\r\n4 atoms\r\n3 bonds\r\n1 atom types\r\n2 bond types\r\n12 extra bond per atom\r\n\
        0 4 xlo xhi\r\n0 4 ylo yhi\r\n0 4 zlo zhi\r\n\r\n\
        Atoms # bpm/sphere\r\n1 1 1 1.0 1.0 0.5 0.5 0.5\r\n2 1 1 1.0 1.0 1.5 0.5 0.5\r\n\
        4 0 1 0.8 3.0 3.5 0.5 0.5\r\n3 7 1 1.0 1.0 2.5 0.5 0.5\r\n\
        Bonds\r\n1 1 1 2\r\n2 2 2 3 # second\r\n\r\n3 1 3 4\r\n\
        Pair Coeffs # granular\r\n1 1 gran 2.0\r\n";

    #[test]
    fn parses_a_bpm_sphere_file() {
        let d = parse(BPM).unwrap();
        assert_eq!(
            (d.title.as_str(), d.style, d.atom_types, d.bond_types),
            ("bonded", AtomStyle::BpmSphere, 1, 2)
        );
        let mols: Vec<(u64, u64)> = d.atoms.iter().map(|a| (a.id, a.molecule)).collect();
        assert_eq!(mols, [(1, 1), (2, 1), (3, 7), (4, 0)]);
        assert_eq!(
            (d.atoms[3].diameter, d.atoms[3].density, d.atoms[3].pos),
            (0.8, 3.0, [3.5, 0.5, 0.5])
        );
        let b: Vec<LammpsBond> = vec![
            LammpsBond {
                id: 1,
                kind: 1,
                i: 1,
                j: 2,
            },
            LammpsBond {
                id: 2,
                kind: 2,
                i: 2,
                j: 3,
            },
            LammpsBond {
                id: 3,
                kind: 1,
                i: 3,
                j: 4,
            },
        ];
        assert_eq!(d.bonds, b);
        assert!(d.atoms.iter().all(|a| a.vel == [0.0; 3] && a.image == [0; 3]));
    }

    #[test]
    fn infers_the_style_without_a_hint() {
        let d = parse(&SPHERE.replace("Atoms # sphere", "Atoms")).unwrap();
        assert_eq!(d, parse(SPHERE).unwrap());
        let d = parse(&BPM.replace("Atoms # bpm/sphere", "Atoms # ")).unwrap();
        assert_eq!(d, parse(BPM).unwrap());
        // 11 fields: bpm/sphere with image flags.
        let t = "t\n1 atoms\n1 atom types\nAtoms\n\n5 2 1 1 1 0 0 0 1 1 1\n";
        let d = parse(t).unwrap();
        assert_eq!((d.style, d.atoms[0].molecule, d.atoms[0].image), (AtomStyle::BpmSphere, 2, [1; 3]));
        assert_eq!((d.lo, d.hi), ([-0.5; 3], [0.5; 3]));
        // A hint that contradicts the field count.
        let e = parse(&SPHERE.replace("Atoms # sphere", "Atoms # bpm/sphere"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 22: Atoms: expected 8 fields") && e.contains("hint on line 20"),
            "{e}"
        );
        // Rows that change style midway.
        let e = parse(&BPM.replace("Atoms # bpm/sphere", "Atoms").replace("4 0 1 0.8", "4 1 0.8"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 15: Atoms: expected 8 fields") && e.contains("inferred from line 13"),
            "{e}"
        );
    }

    fn awkward() -> LammpsData {
        let atom = |id, kind, molecule, x: f64| LammpsAtom {
            id,
            kind,
            molecule,
            diameter: 0.1 + 0.2,
            density: 1e-300,
            pos: [x, -x / 3.0, 5e-324],
            image: [i32::MIN, 0, i32::MAX],
            vel: [1.0 / 3.0, -2.5e-17, 1e300],
            omega: [f64::MAX, f64::MIN_POSITIVE, -0.0],
        };
        LammpsData {
            title: "awkward # floats".into(),
            style: AtomStyle::BpmSphere,
            lo: [-1e308, 0.1, -0.0],
            hi: [1e308, 0.30000000000000004, 1e-10],
            atom_types: 3,
            bond_types: 1,
            atoms: vec![
                atom(1, 1, 0, 0.7),
                atom(9, 3, 4, -123456.789),
                atom(u64::MAX, 2, u64::MAX, 2.0f64.sqrt()),
            ],
            bonds: vec![
                LammpsBond {
                    id: 5,
                    kind: 1,
                    i: u64::MAX,
                    j: 1,
                },
                LammpsBond {
                    id: 2,
                    kind: 1,
                    i: 9,
                    j: 1,
                },
            ],
        }
    }

    #[test]
    fn round_trips_exactly() {
        let d = awkward();
        let text = write(&d);
        assert_eq!(parse(&text).unwrap(), d, "{text}");
        // The longest row stays within LAMMPS's 256-character line buffer.
        assert!(text.lines().all(|l| l.len() < 256));
        let mut s = d.clone();
        s.style = AtomStyle::Sphere;
        s.bonds.clear();
        s.bond_types = 0;
        s.atoms.iter_mut().for_each(|a| a.molecule = 0);
        let text = write(&s);
        assert!(!text.contains("bond"), "{text}");
        assert_eq!(parse(&text).unwrap(), s);
        let e = LammpsData {
            atoms: vec![],
            bonds: vec![],
            ..d
        };
        assert_eq!(parse(&write(&e)).unwrap(), e);
        for f in [parse(SPHERE).unwrap(), parse(BPM).unwrap()] {
            assert_eq!(parse(&write(&f)).unwrap(), f);
        }
    }

    #[test]
    fn reads_plain_and_gzip_files() {
        use std::io::Write as _;
        let dir = tempfile::tempdir().unwrap();
        let plain = dir.path().join("data.lmp");
        std::fs::write(&plain, BPM).unwrap();
        let gz = dir.path().join("data.lmp.gz");
        let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        enc.write_all(BPM.as_bytes()).unwrap();
        std::fs::write(&gz, enc.finish().unwrap()).unwrap();
        assert_eq!(read(&plain).unwrap(), parse(BPM).unwrap());
        assert_eq!(read(&gz).unwrap(), parse(BPM).unwrap());
        std::fs::write(&plain, BPM.replace("3 bonds", "4 bonds")).unwrap();
        let e = read(&plain).unwrap_err().to_string();
        assert!(
            e.starts_with(&format!("{}: line 4: header declares 4 bonds", plain.display())),
            "{e}"
        );
        std::fs::write(&plain, [b'a', 0xff, b'\n']).unwrap();
        assert!(read(&plain).unwrap_err().to_string().contains("not a text file"));
        assert!(read(&dir.path().join("missing")).unwrap_err().to_string().contains("cannot read"));
    }

    /// The error of `parse(text)`, which must contain every one of `needles`.
    fn fails(text: &str, needles: &[&str]) {
        match parse(text) {
            Ok(_) => panic!("parsed, expected an error containing {needles:?}:\n{text}"),
            Err(e) => {
                let e = e.to_string();
                assert!(needles.iter().all(|s| e.contains(s)), "error {e:?} lacks one of {needles:?}");
                assert!(!e.contains('\n'), "multi-line error {e:?}");
            }
        }
    }

    #[test]
    fn every_check_is_a_clear_error() {
        fails("", &["line 1", "empty file"]);
        fails(&SPHERE.replace("3 atoms", "4 atoms"), &["line 4:", "declares 4 atoms", "3 rows"]);
        fails(&SPHERE.replace("3 atoms # three spheres", ""), &["line 20:", "no \"N atoms\""]);
        fails("t\n2 atoms\n1 atom types\n", &["line 2:", "no Atoms section"]);
        fails(
            &BPM.replace("3 1 3 4", "3 1 3 5"),
            &["line 21:", "Bonds: atom2: atom-ID 5 is not in the Atoms section"],
        );
        fails(&BPM.replace("3 1 3 4", "3 1 3 3"), &["line 21:", "bonded to itself"]);
        fails(&BPM.replace("3 1 3 4", "2 1 3 4"), &["line 21:", "duplicate bond-ID 2", "line 19"]);
        fails(&BPM.replace("3 7 1", "2 7 1"), &["line 16:", "duplicate atom-ID 2", "line 14"]);
        fails(
            &SPHERE.replace("3 -1e-3", "1 -1e-3"),
            &["line 28:", "Velocities: duplicate atom-ID 1", "line 27"],
        );
        fails(
            &SPHERE.replace("3 -1e-3", "8 -1e-3"),
            &["line 28:", "atom-ID 8 is not in the Atoms section"],
        );
        fails(
            &SPHERE.replace("1 1 1.0 2.2e3 0.5 0.5 0.5 0 0 0", "0 1 1.0 2.2e3 0.5 0.5 0.5 0 0 0"),
            &["line 23:", "atom-ID", "found 0"],
        );
        fails(
            &SPHERE.replace("2 1 1.0 2200.0 1.5", "2 1 1.0 2200.0"),
            &["line 24: Atoms: expected 7 fields", "found 9"],
        );
        fails(
            &SPHERE.replace("1 0.1 0.2 0.3 1 2 3", "1 0.1 0.2 0.3"),
            &["line 27: Velocities: expected 7 fields", "found 4"],
        );
        fails(
            &BPM.replace("1 1 1 2", "1 1 1 2 9"),
            &["line 18: Bonds: expected 4 fields", "found 5"],
        );
        fails(&SPHERE.replace("0 0 0 xy xz yz", "0 0.5 0 xy xz yz"), &["line 6:", "triclinic"]);
        fails(&SPHERE.replace("0 0 0 xy xz yz", "1 0 0 avec"), &["line 6:", "triclinic"]);
        fails(
            &SPHERE.replace("1.5 -0.5 2", "1.5 nan 2"),
            &["line 24: Atoms: y: expected a finite number", "\"nan\""],
        );
        fails(
            &SPHERE.replace("0.1 0.2 0.3", "0.1 inf 0.3"),
            &["line 27: Velocities: vy: expected a finite number"],
        );
        fails(
            &SPHERE.replace("0.0 10.0 xlo", "1e999 10.0 xlo"),
            &["line 8: xlo xhi: expected a finite number"],
        );
        fails(&SPHERE.replace("0.0 10.0 xlo", "10.0 10.0 xlo"), &["line 8:", "xlo < xhi"]);
        fails(
            &SPHERE.replace("3 2 0.5", "3 3 0.5"),
            &["line 22:", "atom-type", "1 to 2", "found 3"],
        );
        fails(&BPM.replace("2 2 2 3", "2 3 2 3"), &["line 19:", "bond-type", "1 to 2", "found 3"]);
        fails(&SPHERE.replace("3 2 0.5 2200", "3 2 0 2200"), &["line 22:", "diameter", "> 0"]);
        fails(&SPHERE.replace("3 2 0.5 2200", "3 2 0.5 -1"), &["line 22:", "density", "> 0"]);
        fails(
            &SPHERE.replace("3 2 0.5 2200", "3 2.0 0.5 2200"),
            &["line 22:", "atom-type", "\"2.0\""],
        );
        fails(&SPHERE.replace("0 -1\n", "0 x\n"), &["line 22:", "iz", "\"x\""]);
        fails(
            &SPHERE.replace("Atoms # sphere", "Atoms # full"),
            &["line 20:", "\"full\"", "not supported"],
        );
        fails(
            &SPHERE.replace("2 atom types", "2 atom types\n3 atoms"),
            &["line 6:", "second \"atoms\"", "line 4"],
        );
        fails(
            &SPHERE.replace("2 atom types", "two atom types"),
            &["line 5:", "atom types", "\"two\""],
        );
        fails(
            &SPHERE.replace("2 atom types", "2 widgets"),
            &["line 5:", "expected a header line", "\"2 widgets\""],
        );
        fails(
            &SPHERE.replace("Velocities", "Velocities\n\nAtoms\n"),
            &["line 28:", "second Atoms section", "line 20"],
        );
        fails(&SPHERE.replace("Velocities", "Extras"), &["line 26:", "Atoms:", "\"Extras\""]);
        fails(
            &SPHERE.replace("2 atom types", "2 atom types\n1 bonds"),
            &["line 6:", "sphere allows no bonds"],
        );
        fails(&format!("{SPHERE}Bonds\n\n1 1 1 2\n"), &["line 31:", "bond-type", "1 to 0"]);
        fails(
            &SPHERE.replace("2 atom types", "2 atom types\n1 bond types"),
            &["line 6:", "1 bond types", "sphere allows no bonds"],
        );
        fails(&BPM.replace("2 bond types", "0 bond types"), &["line 18:", "bond-type", "1 to 0"]);
        fails(&format!("{BPM}Bonds\n\n"), &["second Bonds section"]);
    }

    fn finite() -> impl proptest::strategy::Strategy<Value = f64> {
        use proptest::num::f64::{NEGATIVE, NORMAL, POSITIVE, SUBNORMAL, ZERO};
        POSITIVE | NEGATIVE | NORMAL | SUBNORMAL | ZERO
    }

    proptest::proptest! {
        #![proptest_config(proptest::test_runner::Config { cases: 256, failure_persistence: None, ..Default::default() })]

        #[test]
        fn round_trips_any_finite_values(
            reals in proptest::collection::vec(finite(), 9),
            size in proptest::num::f64::POSITIVE,
            ids in proptest::collection::btree_set(1u64.., 2..6),
            image in proptest::array::uniform3(proptest::num::i32::ANY),
            bpm in proptest::bool::ANY,
        ) {
            let atoms: Vec<LammpsAtom> = ids
                .iter()
                .map(|&id| LammpsAtom {
                    id,
                    kind: 1,
                    molecule: if bpm { id / 2 } else { 0 },
                    diameter: size,
                    density: size,
                    pos: [reals[0], reals[1], reals[2]],
                    image,
                    vel: [reals[3], reals[4], reals[5]],
                    omega: [reals[6], reals[7], reals[8]],
                })
                .collect();
            let bonds = if bpm { vec![LammpsBond { id: 1, kind: 1, i: atoms[0].id, j: atoms[1].id }] } else { vec![] };
            let style = if bpm { AtomStyle::BpmSphere } else { AtomStyle::Sphere };
            let d = LammpsData {
                title: "p".into(),
                style,
                lo: [-size; 3],
                hi: [size; 3],
                atom_types: 1,
                bond_types: u32::from(bpm),
                atoms,
                bonds,
            };
            proptest::prop_assert_eq!(parse(&write(&d)).unwrap(), d);
        }
    }

    /// Deterministic pseudo-random numbers (xorshift).
    fn rng(state: &mut u64) -> u64 {
        *state ^= *state << 13;
        *state ^= *state >> 7;
        *state ^= *state << 17;
        *state
    }

    #[test]
    fn never_panics_on_damaged_input() {
        for text in [SPHERE.to_string(), BPM.to_string(), write(&awkward())] {
            for k in 0..=text.len() {
                if let Some(t) = text.get(..k) {
                    let _ = parse(t);
                }
            }
            let lines: Vec<&str> = text.lines().collect();
            for k in 0..lines.len() {
                let mut l = lines.clone();
                l.remove(k);
                let _ = parse(&l.join("\n"));
            }
        }
        let alphabet = b" \n\t#-+.e0123456789abxyzAtomsBondVelocities";
        let mut state = 0x9e37_79b9_7f4a_7c15;
        for _ in 0..3000 {
            let mut bytes = BPM.as_bytes().to_vec();
            for _ in 0..1 + rng(&mut state) % 4 {
                let at = (rng(&mut state) % bytes.len() as u64) as usize;
                bytes[at] = alphabet[(rng(&mut state) % alphabet.len() as u64) as usize];
            }
            let _ = parse(&String::from_utf8_lossy(&bytes));
        }
        for _ in 0..300 {
            let bytes: Vec<u8> = (0..rng(&mut state) % 300).map(|_| rng(&mut state) as u8).collect();
            let _ = parse(&String::from_utf8_lossy(&bytes));
        }
    }
}
