//! Scene keys that an earlier stage has used up. The box and the body's radii are fixed once
//! `generate` has placed the spheres, the sintering keys once the joints are made, the tool,
//! the grains, the wall mass and the seed of their placement once `compact` has inserted
//! them. A `--config` or `--set` that changes such a key on a later stage cannot take
//! effect; [`keep_used_up`] keeps the value that was used, so that the output's scene
//! document says what was simulated, and the stage warns.

use serde_json::Value;

/// The keys (a dotted path, or a section ending in `.`) used up before `stage` runs.
pub fn used_up_before(stage: &str) -> Vec<&'static str> {
    const GENERATE: &[&str] = &[
        "domain.",
        "silica.thickness",
        "silica.radius_std",
        "silica.radius_clip",
        "silica.loose_packing",
        "silica.order",
    ];
    const SINTER: &[&str] = &["sinter.", "joint.bond_gap", "silica.packing"];
    const COMPACT: &[&str] = &["seed", "abrasive.", "tool.", "upper.", "compact.", "silica.top_layer"];
    match stage {
        "sinter" => GENERATE.to_vec(),
        "compact" => [GENERATE, SINTER].concat(),
        "abrade" => [GENERATE, SINTER, COMPACT].concat(),
        _ => Vec::new(),
    }
}

/// Whether the dotted `key` lies under one of `keys`.
fn covered(key: &str, keys: &[&str]) -> bool {
    keys.iter().any(|k| if k.ends_with('.') { key.starts_with(k) } else { key == *k })
}

/// Restores in `new` every leaf under `keys` that differs from `old` and returns, for each,
/// the key, the value kept and the value asked.
pub fn keep_used_up(old: &Value, new: &mut Value, keys: &[&str]) -> Vec<(String, Value, Value)> {
    let mut kept = Vec::new();
    walk(old, new, "", keys, &mut kept);
    kept
}

fn walk(old: &Value, new: &mut Value, path: &str, keys: &[&str], kept: &mut Vec<(String, Value, Value)>) {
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
        let kept = keep_used_up(&old, &mut new, &used_up_before("compact"));
        assert_eq!(kept, vec![("domain.lx".to_string(), json!(48.0), json!(100.0))]);
        assert_eq!(
            new,
            json!({"seed": 2, "domain": {"lx": 48.0}, "abrade": {"velocity": 0.02}, "compact": {"max_steps": 9}})
        );
        let kept = keep_used_up(&old, &mut new, &used_up_before("abrade"));
        let keys: Vec<&str> = kept.iter().map(|k| k.0.as_str()).collect();
        assert_eq!(keys, ["seed", "compact.max_steps"]);
        assert_eq!(
            new,
            json!({"seed": 1, "domain": {"lx": 48.0}, "abrade": {"velocity": 0.02}, "compact": {"max_steps": 5}})
        );
        assert!(keep_used_up(&old, &mut new, &used_up_before("analyze")).is_empty());
    }
}
