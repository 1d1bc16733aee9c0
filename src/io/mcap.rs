//! MCAP trajectories for Foxglove (`ssdem export mcap`, and `--mcap` on stepping stages).
//!
//! Channels (JSON messages, `jsonschema` schemas embedded from `src/io/schemas/`; zstd chunks;
//! log time = simulation time, one time unit T shown as one second):
//! - `/silica` — `foxglove.PointCloud` per frame: silica and tool spheres as x, y, z (f32) and
//!   rgba (u8), coloured by state ([`INTACT`], [`NEAR_CRACK`], [`DETACHED`], [`TOOL`]).
//!   Removed spheres are left out. One cloud per frame, never one sphere per particle.
//! - `/grains` — `foxglove.SceneUpdate` per frame: one entity per abrasive grain (id
//!   `grain-<g>`, stable across frames) holding its spheres.
//! - `/walls` — `foxglove.SceneUpdate` per frame: the tool body (below its spheres) and the
//!   upper wall (above its rigid layer) as cubes spanning the periodic box.
//! - `/joint_breaks` — `foxglove.SceneUpdate` at each step where joints broke: a marker
//!   sphere per broken joint (id `break-<joint>`), kept for the rest of the recording.
//! - `/series` — `ssdem.Series` per series row: N_d, N_bj, wall height, tool forces, the
//!   friction coefficient |F_x/F_z| on the tool, kinetic energy.
//!
//! A [`McapSink`] is written incrementally: [`McapSink::push`] writes what the system gained
//! since the last call (new frames, breaks, series rows, in time order), so a stage can
//! stream while it runs; [`McapSink::finish`] adds the final state and moves the file into
//! place atomically.

use crate::error::{anyhow, bail, Context, Result};
use crate::model::{joints, Species, Status, System};
use base64::Engine as _;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Colour of an intact silica sphere (linked to the layer, no broken joint).
pub const INTACT: [u8; 4] = [150, 180, 220, 255];
/// Colour of an attached silica sphere with at least one broken joint (beside a crack).
pub const NEAR_CRACK: [u8; 4] = [255, 150, 30, 255];
/// Colour of a detached silica sphere (no intact path to the upper wall's layer).
pub const DETACHED: [u8; 4] = [220, 30, 30, 255];
/// Colour of a tool sphere.
pub const TOOL: [u8; 4] = [90, 90, 90, 255];

const POINT_CLOUD: &str = include_str!("schemas/foxglove.PointCloud.json");
const SCENE_UPDATE: &str = include_str!("schemas/foxglove.SceneUpdate.json");
const SERIES: &str = include_str!("schemas/ssdem.Series.json");

/// Bytes per point of `/silica`: x, y, z as f32, then r, g, b, a.
const STRIDE: usize = 16;

/// Channel ids of the five topics.
struct Channels {
    silica: u16,
    grains: u16,
    walls: u16,
    breaks: u16,
    series: u16,
}

/// An MCAP file being written (under a temporary name until [`McapSink::finish`]).
pub struct McapSink {
    path: PathBuf,
    tmp: PathBuf,
    w: Option<mcap::Writer<BufWriter<File>>>,
    ch: Channels,
    seq: u32,
    last_frame: Option<i64>,
    breaks: usize,
    series: usize,
    points: Vec<u8>,
    /// Asked before each frame, with its step: true stops the file (see [`McapSink::stop_when`]).
    stop: Option<Box<dyn Fn(i64) -> bool + Send>>,
}

/// Simulation time as MCAP nanoseconds (1 T shown as 1 s; negative times clamp to 0).
fn nanos(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}

fn stamp(t: f64) -> Value {
    let ns = nanos(t);
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

fn pose(p: [f64; 3]) -> Value {
    json!({"position": {"x": p[0], "y": p[1], "z": p[2]}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}})
}

fn color(c: [f32; 4]) -> Value {
    json!({"r": c[0], "g": c[1], "b": c[2], "a": c[3]})
}

fn primitive(at: [f64; 3], size: [f64; 3], c: [f32; 4]) -> Value {
    json!({"pose": pose(at), "size": {"x": size[0], "y": size[1], "z": size[2]}, "color": color(c)})
}

/// A `foxglove.SceneEntity` with spheres and cubes (every other primitive list empty).
fn entity(t: f64, id: &str, spheres: Vec<Value>, cubes: Vec<Value>) -> Value {
    json!({
        "timestamp": stamp(t), "frame_id": "world", "id": id,
        "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": false, "metadata": [],
        "arrows": [], "cubes": cubes, "spheres": spheres, "cylinders": [], "lines": [],
        "triangles": [], "texts": [], "models": []
    })
}

/// One frame's positions and statuses (recorded, or the current state).
struct FrameView<'a> {
    step: i64,
    time: f64,
    pos: &'a [[f64; 3]],
    status: &'a [u8],
}

impl McapSink {
    /// Starts an MCAP file for `path` (written as a temporary file beside it).
    pub fn create(path: &Path) -> Result<McapSink> {
        let tmp = super::atomic::temp_path(path);
        let f = File::create(&tmp).with_context(|| format!("{}: cannot create", tmp.display()))?;
        let err = |e: mcap::McapError| anyhow!("{}: cannot write MCAP: {e}", path.display());
        let mut w = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .profile("")
            .library(format!("ssdem {}", crate::VERSION))
            .create(BufWriter::new(f))
            .map_err(err)?;
        let none = BTreeMap::new();
        let pc = w
            .add_schema("foxglove.PointCloud", "jsonschema", POINT_CLOUD.as_bytes())
            .map_err(err)?;
        let su = w
            .add_schema("foxglove.SceneUpdate", "jsonschema", SCENE_UPDATE.as_bytes())
            .map_err(err)?;
        let se = w.add_schema("ssdem.Series", "jsonschema", SERIES.as_bytes()).map_err(err)?;
        let ch = Channels {
            silica: w.add_channel(pc, "/silica", "json", &none).map_err(err)?,
            grains: w.add_channel(su, "/grains", "json", &none).map_err(err)?,
            walls: w.add_channel(su, "/walls", "json", &none).map_err(err)?,
            breaks: w.add_channel(su, "/joint_breaks", "json", &none).map_err(err)?,
            series: w.add_channel(se, "/series", "json", &none).map_err(err)?,
        };
        Ok(McapSink {
            path: path.to_path_buf(),
            tmp,
            w: Some(w),
            ch,
            seq: 0,
            last_frame: None,
            breaks: 0,
            series: 0,
            points: Vec::new(),
            stop: None,
        })
    }

    fn write(&mut self, channel: u16, t: f64, msg: &Value) -> Result<()> {
        let data = serde_json::to_vec(msg).expect("JSON message");
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.seq,
            log_time: nanos(t),
            publish_time: nanos(t),
        };
        self.seq += 1;
        self.w
            .as_mut()
            .expect("open until finish")
            .write_to_known_channel(&header, &data)
            .map_err(|e| anyhow!("{}: cannot write MCAP: {e}", self.path.display()))
    }

    /// Writes everything `sys` holds beyond what was written before: recorded frames after the
    /// last one written, joint breaks and series rows, in time order.
    pub fn push(&mut self, sys: &System) -> Result<()> {
        let fr = &sys.frames;
        let n = sys.particles.len();
        let frames: Vec<usize> = if fr.n == n {
            (0..fr.len()).filter(|&f| self.last_frame.is_none_or(|s| fr.step[f] > s)).collect()
        } else {
            Vec::new()
        };
        self.push_until(sys, frames.last().map(|&f| fr.time[f]))?;
        for f in frames {
            let v = FrameView {
                step: fr.step[f],
                time: fr.time[f],
                pos: fr.positions(f),
                status: fr.statuses(f),
            };
            self.push_until(sys, Some(v.time))?;
            self.frame(sys, &v)?;
        }
        Ok(())
    }

    /// Writes the breaks and series rows up to time `t` (all of them for None).
    fn push_until(&mut self, sys: &System, t: Option<f64>) -> Result<()> {
        let before = |x: f64| t.is_none_or(|t| x <= t);
        while self.breaks < sys.events.len() && before(sys.events.time[self.breaks]) {
            let step = sys.events.step[self.breaks];
            let time = sys.events.time[self.breaks];
            let mut spheres = Vec::new();
            let mut ids = Vec::new();
            while self.breaks < sys.events.len() && sys.events.step[self.breaks] == step {
                let e = &sys.events;
                let k = self.breaks;
                spheres.push(primitive([e.x[k], e.y[k], e.z[k]], [0.5; 3], [1.0, 0.9, 0.0, 1.0]));
                ids.push(e.joint[k]);
                self.breaks += 1;
            }
            let entities: Vec<Value> = spheres
                .into_iter()
                .zip(ids)
                .map(|(s, j)| entity(time, &format!("break-{j}"), vec![s], vec![]))
                .collect();
            self.write(self.ch.breaks, time, &json!({"deletions": [], "entities": entities}))?;
        }
        while self.series < sys.series.len() && before(sys.series[self.series].time) {
            let r = &sys.series[self.series];
            let friction = if r.force_z != 0.0 {
                json!((r.force_x / r.force_z).abs())
            } else {
                Value::Null
            };
            let msg = json!({
                "timestamp": stamp(r.time), "step": r.step, "time": r.time, "detached": r.detached,
                "broken": r.broken, "upper_z": r.upper_z, "force_x": r.force_x, "force_z": r.force_z,
                "kinetic": r.kinetic, "friction": friction
            });
            self.write(self.ch.series, r.time, &msg)?;
            self.series += 1;
        }
        Ok(())
    }

    /// Asks `stop` before each frame, with the frame's step: when it answers true (a signal
    /// arrived), writing fails, the unfinished file is removed and the final path is untouched.
    pub fn stop_when(mut self, stop: impl Fn(i64) -> bool + Send + 'static) -> McapSink {
        self.stop = Some(Box::new(stop));
        self
    }

    /// Writes one frame: the point cloud, the grains and the walls.
    fn frame(&mut self, sys: &System, v: &FrameView) -> Result<()> {
        if self.stop.as_ref().is_some_and(|stop| stop(v.step)) {
            bail!(
                "{}: interrupted at the frame of step {}; nothing was written",
                self.path.display(),
                v.step
            );
        }
        let p = &sys.particles;
        let j = &sys.joints;
        // joints intact at this frame: not broken, or broken later
        let broken: Vec<u8> = (0..j.len())
            .map(|b| (j.broken[b] != 0 && j.broken_step[b] <= v.step) as u8)
            .collect();
        let mut at_frame = p.clone();
        at_frame.status.copy_from_slice(v.status);
        let (start, entries) = j.adjacency(p.len());
        let mut attached = Vec::new();
        crate::analysis::detach::attached(&at_frame, &j.pairs, &j.kind, &broken, &start, &entries, &mut attached);
        let mut cracked = vec![false; p.len()];
        for b in 0..j.len() {
            if broken[b] != 0 && j.kind[b] == joints::SILICA {
                cracked[j.pairs[b][0] as usize] = true;
                cracked[j.pairs[b][1] as usize] = true;
            }
        }
        self.points.clear();
        let (mut tool_lo, mut tool_hi, mut layer_hi) = (f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
        let mut grains: BTreeMap<i64, Vec<Value>> = BTreeMap::new();
        for i in 0..p.len() {
            if v.status[i] == Status::Removed as u8 {
                continue;
            }
            let x = v.pos[i];
            let r = p.radius[i];
            let rgba = match p.species[i] {
                s if s == Species::Abrasive as u8 => {
                    grains
                        .entry(p.grain[i])
                        .or_default()
                        .push(primitive(x, [2.0 * r; 3], [0.55, 0.35, 0.75, 1.0]));
                    continue;
                }
                s if s == Species::Tool as u8 => {
                    tool_lo = tool_lo.min(x[2] - r);
                    tool_hi = tool_hi.max(x[2]);
                    TOOL
                }
                _ => {
                    if v.status[i] == Status::Layer as u8 {
                        layer_hi = layer_hi.max(x[2] + r);
                    }
                    if !attached[i] {
                        DETACHED
                    } else if cracked[i] {
                        NEAR_CRACK
                    } else {
                        INTACT
                    }
                }
            };
            for c in x {
                self.points.extend_from_slice(&(c as f32).to_le_bytes());
            }
            self.points.extend_from_slice(&rgba);
        }
        let f32 = 7;
        let u8t = 1;
        let cloud = json!({
            "timestamp": stamp(v.time), "frame_id": "world", "pose": pose([0.0; 3]), "point_stride": STRIDE,
            "fields": [
                {"name": "x", "offset": 0, "type": f32}, {"name": "y", "offset": 4, "type": f32},
                {"name": "z", "offset": 8, "type": f32}, {"name": "red", "offset": 12, "type": u8t},
                {"name": "green", "offset": 13, "type": u8t}, {"name": "blue", "offset": 14, "type": u8t},
                {"name": "alpha", "offset": 15, "type": u8t}
            ],
            "data": base64::engine::general_purpose::STANDARD.encode(&self.points)
        });
        self.write(self.ch.silica, v.time, &cloud)?;
        let entities: Vec<Value> = grains
            .into_iter()
            .map(|(g, spheres)| entity(v.time, &format!("grain-{g}"), spheres, vec![]))
            .collect();
        self.write(self.ch.grains, v.time, &json!({"deletions": [], "entities": entities}))?;
        let (lx, ly) = (sys.lx, sys.ly);
        let mut walls = Vec::new();
        if tool_lo <= tool_hi {
            let h = 1.0;
            let cube = primitive([0.5 * lx, 0.5 * ly, tool_hi - 0.5 * h], [lx, ly, h], [0.35, 0.35, 0.35, 0.6]);
            walls.push(entity(v.time, "tool", vec![], vec![cube]));
        }
        if layer_hi.is_finite() {
            let h = 1.0;
            let cube = primitive([0.5 * lx, 0.5 * ly, layer_hi + 0.5 * h], [lx, ly, h], [0.3, 0.5, 0.8, 0.4]);
            walls.push(entity(v.time, "upper_wall", vec![], vec![cube]));
        }
        self.write(self.ch.walls, v.time, &json!({"deletions": [], "entities": walls}))?;
        self.last_frame = Some(v.step);
        Ok(())
    }

    /// Writes what is left (the final state as a last frame when it is not one already),
    /// closes the file and moves it into place atomically.
    pub fn finish(mut self, sys: &System) -> Result<()> {
        self.push(sys)?;
        self.push_until(sys, None)?;
        if self.last_frame != Some(sys.step) {
            let v = FrameView {
                step: sys.step,
                time: sys.time,
                pos: &sys.particles.pos,
                status: &sys.particles.status,
            };
            self.frame(sys, &v)?;
        }
        let path = self.path.clone();
        let tmp = self.tmp.clone();
        let mut w = self.w.take().expect("open until finish");
        let result = w
            .finish()
            .map_err(|e| anyhow!("{}: cannot finish MCAP: {e}", path.display()))
            .and_then(|_| {
                w.into_inner()
                    .into_inner()
                    .map_err(|e| anyhow!("{}: cannot write MCAP: {e}", path.display()))
            })
            .and_then(|_| super::atomic::commit(&tmp, &path));
        if result.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        result
    }
}

impl Drop for McapSink {
    /// An unfinished file (an error, an interruption) is removed; the final path is untouched.
    fn drop(&mut self) {
        if self.w.take().is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// `ssdem export mcap IN.h5 -o OUT.mcap`: the snapshot's frames, breaks and series; `stop`
/// is asked before each frame (see [`McapSink::stop_when`]).
pub fn export(sys: &System, out: &Path, stop: impl Fn(i64) -> bool + Send + 'static) -> Result<()> {
    McapSink::create(out)?.stop_when(stop).finish(sys)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::SeriesRow;

    /// `/series` carries the friction coefficient as a magnitude, and its schema says so.
    #[test]
    fn the_series_schema_says_what_is_written() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.mcap");
        let mut sys = System {
            lx: 4.0,
            ly: 4.0,
            ..Default::default()
        };
        sys.series.push(SeriesRow {
            force_x: 0.5,
            force_z: -2.0,
            ..Default::default()
        });
        export(&sys, &path, |_| false).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let msg = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| m.unwrap())
            .find(|m| m.channel.topic == "/series")
            .expect("a /series message");
        let row: Value = serde_json::from_slice(&msg.data).unwrap();
        assert_eq!(row["friction"], json!(0.25), "{row}");
        let schema: Value = serde_json::from_slice(&msg.channel.schema.as_ref().unwrap().data).unwrap();
        let friction = &schema["properties"]["friction"];
        assert_eq!(friction["minimum"], json!(0), "{friction}");
        let said = [friction["description"].as_str().unwrap(), schema["$comment"].as_str().unwrap()];
        for text in said {
            assert!(text.contains("|force_x / force_z|"), "{text}");
        }
    }
}
