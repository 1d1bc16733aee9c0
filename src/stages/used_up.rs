//! Scene keys that an earlier stage has used up. The box and the body's radii are fixed once
//! `generate` has placed the spheres, the sintering keys once the joints are made, the tool,
//! the grains, the wall mass and the seed of their placement once `compact` has inserted
//! them. A `--config` or `--set` that changes such a key on a later stage cannot take
//! effect: a `--set` of one is refused (`stages::load`); from a `--config` document,
//! [`keep_used_up`] keeps the value that was used, so that the output's scene document says
//! what was simulated, and the stage warns.

use serde_json::Value;

/// Keys used up by `generate` (a dotted path, or a section ending in `.`).
const GENERATE: &[&str] = &[
    "domain.",
    "silica.thickness",
    "silica.radius_std",
    "silica.radius_clip",
    "silica.loose_packing",
    "silica.order",
];
/// Keys used up by `sinter`.
const SINTER: &[&str] = &["sinter.", "joint.bond_gap", "silica.packing"];
/// Keys used up by `compact`.
const COMPACT: &[&str] = &["seed", "abrasive.", "tool.", "upper.", "compact.", "silica.top_layer"];

/// The keys (a dotted path, or a section ending in `.`) used up before `stage` runs on an
/// output of `parent`: a compaction continued from a compact output has its grains, its tool
/// and its wall already, and only its own loop (`compact.*`) may change.
pub fn used_up_before(stage: &str, parent: &str) -> Vec<&'static str> {
    match (stage, parent) {
        // a sinter output continued takes no step (its joints are made): its sintering keys
        // stay those it was made with
        ("sinter", "sinter") => [GENERATE, SINTER].concat(),
        ("sinter", _) => GENERATE.to_vec(),
        ("compact", "compact") => [GENERATE, SINTER, COMPACT]
            .concat()
            .into_iter()
            .filter(|&k| k != "compact.")
            .collect(),
        ("compact", _) => [GENERATE, SINTER].concat(),
        ("abrade", _) => [GENERATE, SINTER, COMPACT].concat(),
        _ => Vec::new(),
    }
}

/// The keys that `stage`, run on an output of `parent`, refuses to change (an error rather
/// than [`keep_used_up`]'s warning), given the input's scene document `scene`. `analyze`
/// only reads the state, so it refuses every key but its own (`analyze.*`): a used-up key
/// given to it can only be a mistake, a physics key (`abrade.velocity`, `integration.dt`)
/// would make its output's document describe a run that never happened (and its summary
/// report that velocity), and its output must still be a snapshot ssdem reads (the box, for
/// one, must stay the box of the spheres). The stepping stages refuse nothing here: they keep
/// a used-up key that a `--config` document changes, with a warning, and refuse one that a
/// `--set` changes (`stages::load`).
pub fn refused_in(stage: &str, scene: &Value) -> Vec<String> {
    match (stage, scene) {
        ("analyze", _) => sections(scene).into_iter().filter(|k| k != "analyze.").collect(),
        _ => Vec::new(),
    }
}

/// Every top-level key of the scene document `scene`, as [`keep_used_up`] takes them: a
/// section ending in `.`, a plain key (`seed`) as it is.
pub fn sections(scene: &Value) -> Vec<String> {
    match scene {
        Value::Object(m) => m
            .iter()
            .map(|(k, v)| if v.is_object() { format!("{k}.") } else { k.clone() })
            .collect(),
        _ => Vec::new(),
    }
}

/// The stage that uses the dotted `key` up ("generate", "sinter" or "compact"), if any.
pub fn used_by(key: &str) -> Option<&'static str> {
    [("generate", GENERATE), ("sinter", SINTER), ("compact", COMPACT)]
        .into_iter()
        .find(|(_, keys)| covered(key, keys))
        .map(|(stage, _)| stage)
}

/// Whether the dotted `key` lies under one of `keys`.
fn covered<S: AsRef<str>>(key: &str, keys: &[S]) -> bool {
    keys.iter().any(|k| {
        let k = k.as_ref();
        if k.ends_with('.') {
            key.starts_with(k)
        } else {
            key == k
        }
    })
}

/// Restores in `new` every leaf under `keys` that differs from `old` and returns, for each,
/// the key, the value kept and the value asked.
pub fn keep_used_up<S: AsRef<str>>(old: &Value, new: &mut Value, keys: &[S]) -> Vec<(String, Value, Value)> {
    let mut kept = Vec::new();
    walk(old, new, "", keys, &mut kept);
    kept
}

fn walk<S: AsRef<str>>(old: &Value, new: &mut Value, path: &str, keys: &[S], kept: &mut Vec<(String, Value, Value)>) {
    match (old, new) {
        (Value::Object(o), Value::Object(n)) => {
            for (k, nv) in n.iter_mut() {
                let p = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                match o.get(k) {
                    Some(ov) => walk(ov, nv, &p, keys, kept),
                    None if covered(&p, keys) && !nv.is_null() => {
                        kept.push((p, Value::Null, nv.clone()));
                        *nv = Value::Null;
                    }
                    None => {}
                }
            }
        }
        (o, n) if o != n && covered(path, keys) => {
            kept.push((path.to_string(), o.clone(), n.clone()));
            *n = o.clone();
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn only_used_up_keys_are_kept() {
        let old = json!({"seed": 1, "domain": {"lx": 48.0}, "abrade": {"velocity": 0.01}, "compact": {"max_steps": 5}});
        let mut new = json!({"seed": 2, "domain": {"lx": 100.0}, "abrade": {"velocity": 0.02}, "compact": {"max_steps": 9}});
        let kept = keep_used_up(&old, &mut new, &used_up_before("compact", "sinter"));
        assert_eq!(kept, vec![("domain.lx".to_string(), json!(48.0), json!(100.0))]);
        assert_eq!(
            new,
            json!({"seed": 2, "domain": {"lx": 48.0}, "abrade": {"velocity": 0.02}, "compact": {"max_steps": 9}})
        );
        let kept = keep_used_up(&old, &mut new, &used_up_before("abrade", "compact"));
        let keys: Vec<&str> = kept.iter().map(|k| k.0.as_str()).collect();
        assert_eq!(keys, ["seed", "compact.max_steps"]);
        assert_eq!(
            new,
            json!({"seed": 1, "domain": {"lx": 48.0}, "abrade": {"velocity": 0.02}, "compact": {"max_steps": 5}})
        );
        assert!(keep_used_up(&old, &mut new, &used_up_before("analyze", "abrade")).is_empty());
        // a continued compaction: the grains' seed is used up, its own loop is not
        let again = used_up_before("compact", "compact");
        assert!(covered("seed", &again) && covered("abrasive.grains", &again) && !covered("compact.max_steps", &again));
    }

    #[test]
    fn analyze_refuses_every_key_but_its_own() {
        let scene = json!({"seed": 3, "domain": {"lx": 12.0}, "abrade": {"velocity": 0.01}, "analyze": {"bin": 1.0}});
        let refused = refused_in("analyze", &scene);
        for key in ["domain.lx", "seed", "abrade.velocity", "integration.dt"] {
            assert_eq!(covered(key, &refused), key != "integration.dt", "{key}");
        }
        assert!(!covered("analyze.bin", &refused));
        let mut asked = json!({"seed": 3, "domain": {"lx": 12.0}, "abrade": {"velocity": 0.02}, "analyze": {"bin": 2.0}});
        let got = keep_used_up(&scene, &mut asked, &refused);
        assert_eq!(got, vec![("abrade.velocity".to_string(), json!(0.01), json!(0.02))]);
        assert!(
            refused_in("abrade", &scene).is_empty(),
            "the stepping stages refuse only a --set, in load"
        );
        assert_eq!(used_by("domain.lx"), Some("generate"));
        assert_eq!(used_by("seed"), Some("compact"));
        assert_eq!(used_by("analyze.bin"), None);
        assert_eq!(used_by("abrade.velocity"), None);
    }
}
