//! XDMF 3 descriptions for ParaView (`ssdem export xdmf IN.h5` writes `IN.xdmf` beside it).
//!
//! A temporal collection with one uniform grid per frame of `/particles/all/position`:
//! Polyvertex topology over the N spheres, geometry a HyperSlab of `position/value` (frame f,
//! all spheres, x y z), per-frame `status` a HyperSlab of `status/value`, and the
//! time-independent `radius` and `species`. Nothing is copied: the XDMF file only points into
//! the snapshot (by file name, so the two travel together).

use super::h5util::Reader;
use crate::error::{anyhow, bail, Result};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The XDMF path written for a snapshot: the same name with the extension `.xdmf`.
pub fn path_for(h5: &Path) -> PathBuf {
    h5.with_extension("xdmf")
}

/// The XDMF document for a snapshot with `n` spheres and frames at `times`, whose file name
/// (as the XDMF refers to it) is `file`.
pub fn document(file: &str, n: usize, times: &[f64], has_status: bool) -> String {
    let t = times.len();
    // the file name is text of the XML: &, < and > in it are escaped
    let file = file.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;");
    let h5 = |ds: &str| format!("{file}:/particles/all/{ds}");
    let mut x = String::new();
    x.push_str("<?xml version=\"1.0\" ?>\n<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n<Xdmf Version=\"3.0\">\n <Domain>\n");
    x.push_str("  <Grid Name=\"trajectory\" GridType=\"Collection\" CollectionType=\"Temporal\">\n");
    for (f, time) in times.iter().enumerate() {
        let _ = write!(
            x,
            r#"   <Grid Name="frame {f}" GridType="Uniform">
    <Time Value="{time:?}"/>
    <Topology TopologyType="Polyvertex" NumberOfElements="{n}" NodesPerElement="1"/>
    <Geometry GeometryType="XYZ">
     <DataItem ItemType="HyperSlab" Dimensions="1 {n} 3" Type="HyperSlab">
      <DataItem Dimensions="3 3" Format="XML">{f} 0 0 1 1 1 1 {n} 3</DataItem>
      <DataItem Dimensions="{t} {n} 3" NumberType="Float" Precision="8" Format="HDF">{pos}</DataItem>
     </DataItem>
    </Geometry>
    <Attribute Name="radius" AttributeType="Scalar" Center="Node">
     <DataItem Dimensions="{n}" NumberType="Float" Precision="8" Format="HDF">{radius}</DataItem>
    </Attribute>
    <Attribute Name="species" AttributeType="Scalar" Center="Node">
     <DataItem Dimensions="{n}" NumberType="Int" Precision="4" Format="HDF">{species}</DataItem>
    </Attribute>
"#,
            pos = h5("position/value"),
            radius = h5("radius"),
            species = h5("species"),
        );
        if has_status {
            let _ = write!(
                x,
                r#"    <Attribute Name="status" AttributeType="Scalar" Center="Node">
     <DataItem ItemType="HyperSlab" Dimensions="1 {n}" Type="HyperSlab">
      <DataItem Dimensions="3 2" Format="XML">{f} 0 1 1 1 {n}</DataItem>
      <DataItem Dimensions="{t} {n}" NumberType="UChar" Precision="1" Format="HDF">{status}</DataItem>
     </DataItem>
    </Attribute>
"#,
                status = h5("status/value"),
            );
        }
        x.push_str("   </Grid>\n");
    }
    x.push_str("  </Grid>\n </Domain>\n</Xdmf>\n");
    x
}

/// Writes `IN.xdmf` beside the snapshot `h5` (atomically); returns its path.
pub fn export(h5: &Path) -> Result<PathBuf> {
    let r = Reader::open(h5)?;
    let fp = r.path.clone();
    if !r.has("/particles/all/position/value") {
        bail!("{fp}: missing dataset /particles/all/position/value (not an ssdem snapshot)");
    }
    let times: Vec<f64> = r.vec("/particles/all/position/time", None)?;
    let radius: Vec<f64> = r.vec("/particles/all/radius", None)?;
    let n = radius.len();
    r.array::<f64>("/particles/all/position/value", &[Some(times.len()), Some(n), Some(3)])?;
    let has_status = r.has("/particles/all/status/value");
    let file = h5
        .file_name()
        .map(|s| s.to_string_lossy().to_string())
        .ok_or_else(|| anyhow!("{fp}: not a file name"))?;
    let out = path_for(h5);
    let doc = document(&file, n, &times, has_status);
    super::atomic::write_atomically(&out, |tmp| {
        std::fs::write(tmp, doc).map_err(|e| anyhow!("{}: cannot write: {e}", out.display()))
    })?;
    Ok(out)
}
