//! Thin helpers over hdf5-metno: datasets with `unit` attributes, string attributes, and
//! checked reads whose errors name the file, the dataset and the expected shape.

use crate::error::{anyhow, bail, Result};
use hdf5::types::VarLenUnicode;
use hdf5::{Group, H5Type, Location};
use ndarray::{Array1, Array2};

/// A string as an HDF5 variable-length UTF-8 value.
pub fn vstr(s: &str) -> VarLenUnicode {
    s.parse().unwrap_or_else(|_| "".parse().expect("empty string"))
}

/// Writes a scalar string attribute.
pub fn attr_str(loc: &Location, name: &str, value: &str) -> hdf5::Result<()> {
    loc.new_attr::<VarLenUnicode>().create(name)?.write_scalar(&vstr(value))
}

/// Writes a scalar attribute.
pub fn attr<T: H5Type>(loc: &Location, name: &str, value: T) -> hdf5::Result<()> {
    loc.new_attr::<T>().create(name)?.write_scalar(&value)
}

/// Writes a 1-D dataset with an optional unit.
pub fn ds1<T: H5Type + Clone>(g: &Group, name: &str, data: &[T], unit: Option<&str>) -> hdf5::Result<()> {
    let arr = Array1::from(data.to_vec());
    let ds = g.new_dataset_builder().with_data(&arr).create(name)?;
    if let Some(u) = unit {
        attr_str(&ds, "unit", u)?;
    }
    Ok(())
}

/// Writes an `[N][K]` dataset from rows, with an optional unit.
pub fn ds2<T: H5Type + Clone + Default, const K: usize>(g: &Group, name: &str, rows: &[[T; K]], unit: Option<&str>) -> hdf5::Result<()> {
    let flat: Vec<T> = rows.iter().flat_map(|r| r.iter().cloned()).collect();
    let arr = Array2::from_shape_vec((rows.len(), K), flat).expect("shape");
    let ds = g.new_dataset_builder().with_data(&arr).create(name)?;
    if let Some(u) = unit {
        attr_str(&ds, "unit", u)?;
    }
    Ok(())
}

/// A checked reader of one HDF5 file.
pub struct Reader {
    /// The open file.
    pub file: hdf5::File,
    /// Its path, for messages.
    pub path: String,
}

impl Reader {
    /// Opens a file, with an error that says when it is not HDF5.
    pub fn open(path: &std::path::Path) -> Result<Reader> {
        let p = path.display().to_string();
        if !path.exists() {
            bail!("{p}: no such file");
        }
        if path.is_dir() {
            bail!("{p}: is a directory; expected an ssdem snapshot (.h5)");
        }
        let file = hdf5::File::open(path).map_err(|e| {
            let e = e.to_string();
            // HDF5 locks a file that a writer holds open (errno 11: EAGAIN); a file system
            // without locks (NFS, Lustre: ENOSYS) fails the lock too
            if e.contains("unable to lock file, errno = 11") {
                anyhow!("{p}: open for writing in another program (HDF5's file lock); close it there, or set HDF5_USE_FILE_LOCKING=FALSE to read it anyway, at the risk of reading it half-written ({e})")
            } else if e.contains("unable to lock file") {
                anyhow!("{p}: HDF5 cannot lock files on this file system; set HDF5_USE_FILE_LOCKING=FALSE ({e})")
            } else {
                anyhow!("{p}: not a readable HDF5 file ({e})")
            }
        })?;
        Ok(Reader { file, path: p })
    }

    /// Opens a group.
    pub fn group(&self, name: &str) -> Result<Group> {
        self.file.group(name).map_err(|_| anyhow!("{}: missing group {name}", self.path))
    }

    /// Whether a link exists.
    pub fn has(&self, name: &str) -> bool {
        // check each path component so that a missing parent is not an error
        let mut cur = String::new();
        for part in name.trim_start_matches('/').split('/') {
            cur.push('/');
            cur.push_str(part);
            if !self.file.link_exists(&cur) {
                return false;
            }
        }
        true
    }

    fn dataset(&self, name: &str) -> Result<hdf5::Dataset> {
        if !self.has(name) {
            bail!("{}: missing dataset {name}", self.path);
        }
        self.file
            .dataset(name)
            .map_err(|e| anyhow!("{}: cannot open dataset {name}: {e}", self.path))
    }

    /// Reads a 1-D dataset of length `n` (any length when `None`).
    pub fn vec<T: H5Type>(&self, name: &str, n: Option<usize>) -> Result<Vec<T>> {
        let ds = self.dataset(name)?;
        let shape = ds.shape();
        if shape.len() != 1 || n.is_some_and(|n| shape[0] != n) {
            bail!(
                "{}: dataset {name}: expected shape [{}], found {shape:?}",
                self.path,
                n.map(|n| n.to_string()).unwrap_or("N".into())
            );
        }
        self.check_dtype::<T>(&ds, name)?;
        ds.read_raw::<T>()
            .map_err(|e| anyhow!("{}: dataset {name}: expected {} values ({e})", self.path, T::type_descriptor()))
    }

    /// Refuses a dataset whose stored type HDF5 would convert with a loss: floats of another
    /// width (an f32 position is not the f64 state that continues to the bit), floats read as
    /// integers (truncated), signed integers read as unsigned (negative values clipped to 0)
    /// or integers wider than the reader's (clipped). A narrower integer of a type that holds
    /// all its values, and an enum or boolean of such a base (as h5py writes numpy's bool),
    /// are read as they are.
    fn check_dtype<T: H5Type>(&self, ds: &hdf5::Dataset, name: &str) -> Result<()> {
        let want = T::type_descriptor();
        let found = ds
            .dtype()
            .and_then(|t| t.to_descriptor())
            .map_err(|e| anyhow!("{}: dataset {name}: unreadable type ({e})", self.path))?;
        if lossless(&found, &want) {
            Ok(())
        } else {
            bail!(
                "{}: dataset {name}: expected {want} values, found {found} (converting them would change them)",
                self.path
            )
        }
    }

    /// Reads a dataset of any rank as a flat vector; `shape` gives each extent (None: any,
    /// shown as N in the error).
    /// Returns the values and the actual shape.
    pub fn array<T: H5Type>(&self, name: &str, shape: &[Option<usize>]) -> Result<(Vec<T>, Vec<usize>)> {
        let ds = self.dataset(name)?;
        let found = ds.shape();
        let ok = found.len() == shape.len() && found.iter().zip(shape).all(|(&f, want)| want.is_none_or(|w| w == f));
        if !ok {
            let want: Vec<String> = shape.iter().map(|w| w.map(|w| w.to_string()).unwrap_or("N".into())).collect();
            bail!(
                "{}: dataset {name}: expected shape [{}], found {found:?}",
                self.path,
                want.join(", ")
            );
        }
        self.check_dtype::<T>(&ds, name)?;
        let flat = ds
            .read_raw::<T>()
            .map_err(|e| anyhow!("{}: dataset {name}: expected {} values ({e})", self.path, T::type_descriptor()))?;
        Ok((flat, found))
    }

    /// Reads an `[n][K]` dataset.
    pub fn rows<T: H5Type + Copy + Default, const K: usize>(&self, name: &str, n: Option<usize>) -> Result<Vec<[T; K]>> {
        let (flat, _) = self.array::<T>(name, &[n, Some(K)])?;
        Ok(flat
            .chunks_exact(K)
            .map(|c| {
                let mut r = [T::default(); K];
                r.copy_from_slice(c);
                r
            })
            .collect())
    }

    /// Reads a scalar string dataset.
    pub fn string(&self, name: &str) -> Result<String> {
        let ds = self.dataset(name)?;
        let s: VarLenUnicode = ds
            .read_scalar()
            .map_err(|e| anyhow!("{}: dataset {name}: expected a scalar string ({e})", self.path))?;
        checked_utf8(&s).ok_or_else(|| anyhow!("{}: dataset {name}: expected UTF-8 text, found invalid bytes", self.path))
    }

    /// Reads a scalar attribute of an object.
    pub fn attr<T: H5Type>(&self, object: &str, name: &str) -> Result<T> {
        let loc: Location = if self.has(object) || object == "/" {
            let g = self.file.group(object);
            match g {
                Ok(g) => (*g).clone(),
                Err(_) => {
                    let ds = self.dataset(object)?;
                    let l: &Location = &ds;
                    l.clone()
                }
            }
        } else {
            bail!("{}: missing {object}", self.path);
        };
        let a = loc
            .attr(name)
            .map_err(|_| anyhow!("{}: {object}: missing attribute {name}", self.path))?;
        a.read_scalar::<T>()
            .map_err(|e| anyhow!("{}: {object}: attribute {name} has the wrong type ({e})", self.path))
    }

    /// Whether the group `object` has the attribute `name`.
    pub fn has_attr(&self, object: &str, name: &str) -> bool {
        self.file.group(object).is_ok_and(|g| g.attr(name).is_ok())
    }

    /// Reads a scalar string attribute.
    pub fn attr_str(&self, object: &str, name: &str) -> Result<String> {
        let s = self.attr::<VarLenUnicode>(object, name)?;
        checked_utf8(&s).ok_or_else(|| {
            anyhow!(
                "{}: {object}: attribute {name}: expected UTF-8 text, found invalid bytes",
                self.path
            )
        })
    }
}

/// The text of an HDF5 UTF-8 string, or None when its bytes are not valid UTF-8 (a corrupted
/// file: the library does not check, and `as_str` would trust them).
fn checked_utf8(s: &VarLenUnicode) -> Option<String> {
    std::str::from_utf8(s.as_bytes()).ok().map(str::to_string)
}

/// Whether values stored as `found` read as `want` unchanged (see [`Reader::vec`]).
fn lossless(found: &hdf5::types::TypeDescriptor, want: &hdf5::types::TypeDescriptor) -> bool {
    use hdf5::types::{IntSize, TypeDescriptor as D};
    let found = match found {
        D::Enum(e) => e.base_type(),
        D::Boolean => D::Unsigned(IntSize::U1),
        f => f.clone(),
    };
    match (&found, want) {
        (a, b) if a == b => true,
        (D::Unsigned(a), D::Unsigned(b)) | (D::Integer(a), D::Integer(b)) => a <= b,
        (D::Unsigned(a), D::Integer(b)) => a < b,
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::lossless;
    use hdf5::types::{FloatSize, IntSize, TypeDescriptor as D};

    #[test]
    fn only_conversions_that_keep_every_value_are_read() {
        let (u8_, u64_, i32_, i64_) = (
            D::Unsigned(IntSize::U1),
            D::Unsigned(IntSize::U8),
            D::Integer(IntSize::U4),
            D::Integer(IntSize::U8),
        );
        let (f32_, f64_) = (D::Float(FloatSize::U4), D::Float(FloatSize::U8));
        for (found, want) in [(&f64_, &f64_), (&u8_, &u64_), (&i32_, &i64_), (&u8_, &i32_), (&D::Boolean, &u8_)] {
            assert!(lossless(found, want), "{found} as {want}");
        }
        for (found, want) in [
            (&f32_, &f64_),
            (&f64_, &f32_),
            (&f64_, &u8_),
            (&i64_, &u64_),
            (&u64_, &u8_),
            (&u64_, &i64_),
            (&i64_, &i32_),
        ] {
            assert!(!lossless(found, want), "{found} as {want}");
        }
    }
}
