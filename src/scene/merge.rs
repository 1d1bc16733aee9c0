//! Building the resolved scene: defaults ← input document ← `--config` (a partial document,
//! merged like an RFC 7386 JSON merge patch, except that `null` is stored as a value instead
//! of deleting the key: it is how the optional keys say "none", e.g. `compact.pressure`)
//! ← `--set KEY=VALUE` (dotted key, JSON value), in that order (FORMAT.md). Unknown keys are
//! errors that name the key.

use super::Scene;
use crate::error::{bail, Context, Result};
use serde_json::Value;
use std::path::Path;

/// Merges `patch` into `base`: objects recursively; any other value, `null` included,
/// replaces (RFC 7386 would delete a key patched with `null`).
pub fn merge_patch(base: &mut Value, patch: &Value) {
    match (base, patch) {
        (Value::Object(b), Value::Object(p)) => {
            for (k, v) in p {
                match b.get_mut(k) {
                    Some(slot) if slot.is_object() && v.is_object() => merge_patch(slot, v),
                    _ => {
                        b.insert(k.clone(), v.clone());
                    }
                }
            }
        }
        (b, p) => *b = p.clone(),
    }
}

/// Applies one `KEY=VALUE` assignment. The key must exist in the default document; the value
/// is parsed as JSON, falling back to a plain string. An object given for a section is merged
/// into it ([`merge_patch`]), as a `--config` layer is: `--set 'abrade={"velocity":0.02}'`
/// changes the velocity and keeps the section's other keys.
pub fn apply_set(doc: &mut Value, assignment: &str) -> Result<()> {
    let Some((key, raw)) = assignment.split_once('=') else {
        bail!("--set {assignment:?}: expected KEY=VALUE, for example abrade.pressure=7e-6");
    };
    let key = key.trim();
    let all = Scene::every_key();
    let mut known = &all;
    let mut slot = doc;
    let parts: Vec<&str> = key.split('.').collect();
    for (n, part) in parts.iter().enumerate() {
        let Some(next_known) = known.get(part) else {
            let Some(section) = known.as_object() else {
                bail!("--set {key}: {} is a value, not a section", parts[..n].join("."));
            };
            let choices: Vec<String> = section.keys().cloned().collect();
            bail!("--set {key}: unknown key {part:?}; expected one of: {}", choices.join(", "));
        };
        known = next_known;
        if !slot.is_object() {
            bail!("--set {key}: {} is not a section", parts[..n].join("."));
        }
        let obj = slot.as_object_mut().expect("checked");
        // a missing section starts empty (the serde defaults fill it): never from `all`,
        // whose optional keys hold placeholders
        let fresh = if next_known.is_object() {
            Value::Object(Default::default())
        } else {
            Value::Null
        };
        slot = obj.entry(part.to_string()).or_insert(fresh);
    }
    // a number beyond a double (1e400) would otherwise be taken as the string "1e400"
    if raw.trim().parse::<f64>().is_ok_and(|x| x.is_infinite()) && !raw.trim().to_ascii_lowercase().contains("inf") {
        bail!("--set {key}: {raw} is beyond the range of a double; expected a finite number");
    }
    // JSON when it parses as JSON (a repeated key refused), else the text itself
    let value: Value = match super::json::parse(raw) {
        Ok(v) => v,
        Err(e) if serde_json::from_str::<Value>(raw).is_ok() => bail!("--set {key}: {e}"),
        Err(_) => Value::String(raw.to_string()),
    };
    if slot.is_object() && value.is_object() {
        merge_patch(slot, &value);
    } else {
        *slot = value;
    }
    Ok(())
}

/// Deserialises a document into a [`Scene`], naming the offending key on error. `origin`
/// names where the document came from (a file path, or "the resolved scene").
pub fn from_value(doc: Value, origin: &str) -> Result<Scene> {
    let scene: Scene = serde_path_to_error::deserialize(doc).map_err(|e| {
        let path = e.path().to_string();
        anyhow::anyhow!("{origin}: key {path:?}: {}", plain_types(&e.into_inner().to_string()))
    })?;
    Ok(scene)
}

/// Rewrites a serde message in JSON's words: "invalid type: floating point `1.5`, expected
/// u64" becomes "invalid type: number 1.5, expected a whole number ≥ 0". The Rust type names
/// (`f64`, `u64`, `struct Silica`, `sequence`, `map`) mean nothing to a scene's author.
pub fn plain_types(msg: &str) -> String {
    let (head, expected) = match msg.rsplit_once(", expected ") {
        Some((h, e)) => (h, Some(e)),
        None => (msg, None),
    };
    let head = match head.split_once(": ") {
        Some((kind @ ("invalid type" | "invalid value"), got)) => format!("{kind}: {}", plain_got(got)),
        _ => head.to_string(),
    };
    match expected {
        // serde_json ends its own messages with the place: " at line 1 column 13"
        Some(e) => match e.split_once(" at line ") {
            Some((e, place)) => format!("{head}, expected {} at line {place}", plain_expected(e)),
            None => format!("{head}, expected {}", plain_expected(e)),
        },
        None => head,
    }
}

/// The value a document gave, in JSON's words (serde's `Unexpected`).
fn plain_got(got: &str) -> String {
    let ticked = |prefix: &str| got.strip_prefix(prefix).map(|v| v.trim_matches('`').to_string());
    if let Some(v) = ticked("floating point ").or_else(|| ticked("integer ")) {
        return format!("number {v}");
    }
    if let Some(v) = ticked("boolean ") {
        return v;
    }
    match got {
        "sequence" => "an array".into(),
        "map" => "an object".into(),
        "unit" => "null".into(),
        _ => got.to_string(),
    }
}

/// What a key expects, in JSON's words (the visitor's `expecting`).
fn plain_expected(e: &str) -> String {
    if e.starts_with("struct ") || e == "map" || e == "a map" {
        return "an object".into();
    }
    match e {
        "f64" | "f32" => "a number".into(),
        "u64" | "u32" | "u16" | "u8" | "usize" => "a whole number ≥ 0".into(),
        "i64" | "i32" | "i16" | "i8" | "isize" => "a whole number".into(),
        "a boolean" => "true or false".into(),
        "a sequence" => "an array".into(),
        _ => e.to_string(),
    }
}

/// The text of the JSON document at `path` (`what`: "scene" or "pipeline"), with an error that
/// names the file: a snapshot given where a JSON document is expected is named as such.
pub fn read_json_text(path: &Path, what: &str) -> Result<String> {
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    if bytes.starts_with(crate::io::HDF5_SIGNATURE) {
        bail!(
            "{}: an HDF5 file (a snapshot?), not a {what}; expected a JSON {what} document",
            path.display()
        );
    }
    String::from_utf8(bytes).map_err(|e| anyhow::anyhow!("{}: not UTF-8 text ({e}); expected a JSON {what} document", path.display()))
}

/// Reads a JSON document from a file, with an error that names the file.
pub fn read_doc(path: &Path) -> Result<Value> {
    let text = read_json_text(path, "scene")?;
    // a byte-order mark, which some editors write, is no part of the JSON
    let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
    let v: Value = super::json::parse(text).map_err(|e| anyhow::anyhow!("{}: malformed JSON: {e}", path.display()))?;
    if !v.is_object() {
        bail!("{}: expected a JSON object (a scene document)", path.display());
    }
    if v.get("stages").is_some() {
        bail!(
            "{}: a pipeline document (it has \"stages\"), not a scene; run it with `ssdem run {}`, or give its \"scene\" in a file of its own",
            path.display(),
            path.display()
        );
    }
    Ok(v)
}

/// Converts the SI inputs that a layer left in `doc` (`units.pressure_pa`,
/// `units.velocity_m_s`, `units.yield_from_stress`) into their dimensionless keys right after
/// that layer, so that a later layer overrides them in the order of FORMAT.md: `--config
/// si.json --set abrade.pressure=2e-6` gives P̄ = 2e-6. `origin` names the layer in errors.
fn convert_si(doc: &mut Value, origin: &str) -> Result<()> {
    let mut scene = from_value(doc.clone(), origin)?;
    let u = &scene.units;
    if u.pressure_pa.is_none() && u.velocity_m_s.is_none() && !u.yield_from_stress {
        return Ok(());
    }
    super::validate::check_si(u).map_err(|e| anyhow::anyhow!("{origin}: {e}"))?;
    super::validate::apply_si(&mut scene);
    *doc = scene.to_value();
    Ok(())
}

/// Resolves a scene: `base` (an input snapshot's document, or the defaults), then each
/// config file, then each `--set`, converting the SI inputs of each layer after it;
/// validates.
pub fn resolve(base: Option<Value>, configs: &[&Path], sets: &[String]) -> Result<Scene> {
    let origin = if base.is_some() { "the input's scene" } else { "the defaults" };
    resolve_named(base, origin, configs, sets)
}

/// [`resolve`], naming the base document `base_origin` ("in.h5's /ssdem/config") where a
/// value it holds is refused. A non-physical value is named with where it came from: the
/// config file or the `--set` that gave it last, else the base.
pub fn resolve_named(base: Option<Value>, base_origin: &str, configs: &[&Path], sets: &[String]) -> Result<Scene> {
    let mut doc = base.unwrap_or_else(|| Scene::default().to_value());
    convert_si(&mut doc, base_origin)?;
    // (dotted key, where it was given), in the order given
    let mut given: Vec<(String, String)> = Vec::new();
    for path in configs {
        let patch = read_doc(path)?;
        let origin = path.display().to_string();
        leaves(&patch, "", &mut |key| given.push((key, origin.clone())));
        // Check the patch's keys on their own, so that the error names the config file.
        let mut probe = Scene::default().to_value();
        merge_patch(&mut probe, &patch);
        from_value(probe, &origin)?;
        merge_patch(&mut doc, &patch);
        convert_si(&mut doc, &origin)?;
    }
    for s in sets {
        apply_set(&mut doc, s)?;
        // a value of the wrong type is named with the --set that gave it
        let origin = format!("--set {s}");
        from_value(doc.clone(), &origin)?;
        convert_si(&mut doc, &origin)?;
        let key = s.split_once('=').map_or(s.as_str(), |(k, _)| k).trim();
        given.push((key.to_string(), origin));
    }
    let scene = from_value(doc, "scene")?;
    let problems = super::validate::problems(&scene);
    if !problems.is_empty() {
        let named: Vec<String> = problems
            .iter()
            .map(|(keys, text)| {
                let from: Vec<String> = keys
                    .split('/')
                    .map(|k| {
                        let last = given.iter().rev().find(|(g, _)| k == g || k.starts_with(&format!("{g}.")));
                        format!("{k} from {}", last.map_or(base_origin, |(_, o)| o.as_str()))
                    })
                    .collect();
                format!("{text} ({})", from.join(", "))
            })
            .collect();
        bail!("invalid scene: {}", named.join("; "));
    }
    Ok(scene)
}

/// Calls `f` with the dotted key of every leaf of `doc` (a section's keys, not the section).
fn leaves(doc: &Value, prefix: &str, f: &mut impl FnMut(String)) {
    match doc {
        Value::Object(o) => {
            for (k, v) in o {
                let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                leaves(v, &key, f);
            }
        }
        _ if !prefix.is_empty() => f(prefix.to_string()),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_and_merge() {
        let mut doc = Scene::default().to_value();
        apply_set(&mut doc, "abrade.pressure=1e-5").unwrap();
        apply_set(&mut doc, "abrade.recirculate=false").unwrap();
        merge_patch(&mut doc, &serde_json::json!({"domain": {"lx": 20.0}}));
        let s = from_value(doc, "t").unwrap();
        assert_eq!(s.abrade.pressure, 1e-5);
        assert!(!s.abrade.recirculate);
        assert_eq!(s.domain.lx, 20.0);
        assert_eq!(s.domain.ly, 64.0);
        // a number beyond a double is named as such, not taken for a string
        let mut doc = Scene::default().to_value();
        let e = apply_set(&mut doc, "abrade.pressure=1e400").unwrap_err().to_string();
        assert!(e.contains("1e400 is beyond the range of a double"), "{e}");
        // an object value that names a key twice is refused, not merged with the last
        let e = apply_set(&mut doc, r#"domain={"lx": 20.0, "lx": 30.0}"#).unwrap_err().to_string();
        assert!(e.contains("--set domain:") && e.contains("key \"lx\" appears twice"), "{e}");
        apply_set(&mut doc, r#"domain={"lx": 20.0, "ly": 30.0}"#).unwrap();
        assert_eq!(from_value(doc, "t").unwrap().domain.ly, 30.0);
    }

    #[test]
    fn a_non_physical_value_is_named_with_where_it_came_from() {
        let dir = tempfile::tempdir().unwrap();
        let bad = dir.path().join("badpack.json");
        std::fs::write(&bad, r#"{"silica": {"packing": 0.9}}"#).unwrap();
        let e = resolve(None, &[bad.as_path()], &[]).unwrap_err().to_string();
        assert!(
            e.contains("silica.packing = 0.9: expected") && e.contains("(silica.packing from ") && e.contains("badpack.json)"),
            "{e}"
        );
        // a later --set wins, and is named
        let e = resolve(None, &[bad.as_path()], &["silica.packing=0.8".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("(silica.packing from --set silica.packing=0.8)"), "{e}");
        // a value of the base document is named with the base
        let mut doc = Scene::default().to_value();
        doc["integration"]["dt"] = serde_json::json!(-1.0);
        let e = resolve_named(Some(doc), "in.h5's /ssdem/config", &[], &[]).unwrap_err().to_string();
        assert!(
            e.contains("integration.dt = -1") && e.contains("(integration.dt from in.h5's /ssdem/config)"),
            "{e}"
        );
        // a whole section given by --set names the keys under it
        let e = resolve(None, &[], &[r#"silica={"packing":0.9}"#.into()]).unwrap_err().to_string();
        assert!(e.contains(r#"(silica.packing from --set silica={"packing":0.9})"#), "{e}");
        // a body too large to build, and a loose packing that would make the box endless
        let e = resolve(None, &[], &["domain.lx=1e5".into(), "domain.ly=1e5".into()])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("expected a body of at most 1e8 spheres")
                && e.contains("domain.lx from --set domain.lx=1e5, domain.ly from --set domain.ly=1e5, silica.thickness from the defaults"),
            "{e}"
        );
        let e = resolve(None, &[], &["silica.loose_packing=1e-300".into()]).unwrap_err().to_string();
        assert!(
            e.contains("silica.loose_packing = 0.000") || e.contains("silica.loose_packing = 1e-300"),
            "{e}"
        );
    }

    #[test]
    fn unknown_keys_are_named() {
        let mut doc = Scene::default().to_value();
        let e = apply_set(&mut doc, "abrade.presure=1").unwrap_err().to_string();
        assert!(e.contains("presure"), "{e}");
        let mut doc = Scene::default().to_value();
        merge_patch(&mut doc, &serde_json::json!({"contact": {"dampin": 0.1}}));
        let e = from_value(doc, "x.json").unwrap_err().to_string();
        assert!(e.contains("contact") && e.contains("dampin"), "{e}");
    }

    #[test]
    fn a_section_object_is_merged_not_replaced() {
        let mut doc = Scene::default().to_value();
        apply_set(&mut doc, "abrade.pressure=8e-6").unwrap();
        apply_set(&mut doc, r#"abrade={"velocity":0.02}"#).unwrap();
        let s = from_value(doc, "t").unwrap();
        assert_eq!(s.abrade.velocity, 0.02);
        assert_eq!(s.abrade.pressure, 8e-6, "the section's other keys are kept");
        // the same sample as the dotted key: no field falls back to a serde default
        let mut a = Scene::default().to_value();
        apply_set(&mut a, r#"silica={"thickness":4}"#).unwrap();
        let mut b = Scene::default().to_value();
        apply_set(&mut b, "silica.thickness=4").unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn si_inputs_yield_to_a_later_set() {
        let dir = std::env::temp_dir().join(format!("ssdem-si-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let si = dir.join("si.json");
        std::fs::write(&si, r#"{"units": {"pressure_pa": 1e6, "velocity_m_s": 1.0}}"#).unwrap();
        let s = resolve(None, &[si.as_path()], &["abrade.pressure=2e-6".into()]).unwrap();
        assert_eq!(s.abrade.pressure, 2e-6, "the later --set wins");
        assert_eq!(s.abrade.velocity, s.units.velocity_to_dimless(1.0), "the SI speed holds");
        assert_eq!(s.units.pressure_pa, None);
        // the other order: the SI key given last wins
        let s = resolve(None, &[], &["abrade.pressure=2e-6".into(), "units.pressure_pa=1e6".into()]).unwrap();
        assert_eq!(s.abrade.pressure, s.units.pressure_to_dimless(1e6));
        // a bad SI input is named under its own key
        let e = resolve(None, &[], &["units.pressure_pa=-1e6".into()]).unwrap_err().to_string();
        assert!(e.contains("units.pressure_pa") && e.contains("-1000000"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn wrong_type_is_named() {
        let mut doc = Scene::default().to_value();
        apply_set(&mut doc, "integration.dt=fast").unwrap();
        let e = from_value(doc, "scene").unwrap_err().to_string();
        assert!(e.contains("integration.dt"), "{e}");
        assert!(e.contains(r#"string "fast", expected a number"#), "{e}");
    }

    #[test]
    fn type_errors_speak_json_not_rust() {
        let cases = [
            ("seed=1.5", "invalid type: number 1.5, expected a whole number ≥ 0"),
            ("seed=-1", "invalid value: number -1, expected a whole number ≥ 0"),
            ("silica={\"thickness\":[1]}", "invalid type: an array, expected a number"),
            ("silica=3", "invalid type: number 3, expected an object"),
            ("integration.dt=true", "invalid type: true, expected a number"),
            ("silica.thickness=null", "invalid type: null, expected a number"),
            ("joint.shear=3", "invalid type: number 3, expected true or false"),
        ];
        for (set, want) in cases {
            let mut doc = Scene::default().to_value();
            apply_set(&mut doc, set).unwrap();
            let e = from_value(doc, "scene").unwrap_err().to_string();
            assert!(e.ends_with(want), "--set {set}: {e}");
            for rust in ["f64", "u64", "struct ", "sequence", "`"] {
                assert!(!e.contains(rust), "--set {set}: {e}");
            }
        }
        // messages with no type in them pass unchanged
        assert_eq!(plain_types("missing field `x`"), "missing field `x`");
        assert_eq!(
            plain_types("invalid type: floating point `1.5`, expected u64 at line 1 column 13"),
            "invalid type: number 1.5, expected a whole number ≥ 0 at line 1 column 13"
        );
    }
}
