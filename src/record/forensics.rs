//! Desync forensics: compares two simulation states subsystem by subsystem and field by field
//! (through their serde trees), and names the first divergent field. Used by `synctest`, by
//! `replay verify`, and by a lockstep peer whose hash differs from the host's.
//! May import: sim, assets, serde, serde_json.

use serde::Serialize;
use serde_json::Value;

use crate::sim::hash::hex;
use crate::sim::Sim;

/// Most differing fields listed in a report.
pub const MAX_FIELDS: usize = 40;

/// One differing field.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FieldDiff {
    /// Path of the field, e.g. `cars[2].wheels[0].omega`.
    pub path: String,
    /// Value on the reference side.
    pub expected: String,
    /// Value on the side under test.
    pub actual: String,
}

/// A comparison of two states of the same tick.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DesyncReport {
    /// The tick compared.
    pub tick: u32,
    /// Reference total hash.
    pub expected_hash: String,
    /// Hash under test.
    pub actual_hash: String,
    /// First differing subsystem (`car N`, `physics world`, `race state`).
    pub subsystem: Option<String>,
    /// The first field that differs, if any.
    pub first_field: Option<String>,
    /// Differing fields, in a fixed order (cars by slot, then bodies, then race), at most [`MAX_FIELDS`].
    pub fields: Vec<FieldDiff>,
}

fn leaf(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        other => {
            let s = other.to_string();
            if s.len() > 80 {
                format!("{}...", &s[..80])
            } else {
                s
            }
        }
    }
}

/// Appends the fields where `a` and `b` differ under `path`.
pub fn diff_values(a: &Value, b: &Value, path: &str, out: &mut Vec<FieldDiff>) {
    if out.len() >= MAX_FIELDS || a == b {
        return;
    }
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            for (k, va) in x {
                let sub = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                match y.get(k) {
                    Some(vb) => diff_values(va, vb, &sub, out),
                    None => out.push(FieldDiff {
                        path: sub,
                        expected: leaf(va),
                        actual: "(missing)".into(),
                    }),
                }
            }
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => {
            for (i, (va, vb)) in x.iter().zip(y).enumerate() {
                diff_values(va, vb, &format!("{path}[{i}]"), out);
            }
        }
        _ => out.push(FieldDiff {
            path: path.to_string(),
            expected: leaf(a),
            actual: leaf(b),
        }),
    }
}

fn tree<T: Serialize>(value: &T) -> Value {
    serde_json::to_value(value).unwrap_or(Value::Null)
}

/// Compares `actual` against `expected` (both at the same tick).
pub fn compare(expected: &Sim, actual: &Sim) -> DesyncReport {
    let (he, ha) = (expected.hash_breakdown(), actual.hash_breakdown());
    let mut fields = Vec::new();
    for (slot, (ce, ca)) in expected.cars().iter().zip(actual.cars()).enumerate() {
        let prefix = format!("cars[{slot}]");
        diff_values(&tree(ce), &tree(ca), &prefix, &mut fields);
        let (be, ba) = (
            &expected.physics().world.bodies[ce.body],
            &actual.physics().world.bodies[ca.body],
        );
        let pose = |b: &rapier3d::prelude::RigidBody| tree(&(b.position(), b.linvel(), b.angvel()));
        diff_values(
            &pose(be),
            &pose(ba),
            &format!("{prefix}.body(position, linvel, angvel)"),
            &mut fields,
        );
        diff_values(
            &tree(&expected.bots()[slot]),
            &tree(&actual.bots()[slot]),
            &format!("bots[{slot}]"),
            &mut fields,
        );
    }
    for ((he_, be), (_, ba)) in expected
        .physics()
        .world
        .bodies
        .iter()
        .zip(actual.physics().world.bodies.iter())
    {
        let (i, _) = he_.into_raw_parts();
        diff_values(&tree(be), &tree(ba), &format!("physics.bodies[{i}]"), &mut fields);
    }
    diff_values(&tree(expected.race()), &tree(actual.race()), "race", &mut fields);
    DesyncReport {
        tick: actual.tick().0,
        expected_hash: hex(he.total),
        actual_hash: hex(ha.total),
        subsystem: he.first_difference(&ha),
        first_field: fields.first().map(|f| f.path.clone()),
        fields,
    }
}

impl DesyncReport {
    /// A readable summary.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "tick {}: expected hash {}, got {}; first differing subsystem: {}; first field: {}\n",
            self.tick,
            self.expected_hash,
            self.actual_hash,
            self.subsystem.as_deref().unwrap_or("none"),
            self.first_field.as_deref().unwrap_or("none")
        );
        for f in &self.fields {
            s.push_str(&format!("  {}: expected {}, got {}\n", f.path, f.expected, f.actual));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::assets::Assets;
    use crate::sim::input::FrameInputs;
    use crate::sim::Driver;

    #[test]
    fn a_perturbed_state_is_traced_to_its_car_and_field() {
        let assets = Assets::embedded().unwrap();
        let setup = assets
            .setup("arena", &[("coupe", Driver::Bot), ("hatch", Driver::Bot)], 1)
            .unwrap();
        let mut a = Sim::new(&setup).unwrap();
        let mut b = Sim::new(&setup).unwrap();
        for _ in 0..30 {
            a.step(&FrameInputs::neutral(2));
            b.step(&FrameInputs::neutral(2));
        }
        assert_eq!(compare(&a, &b).fields, vec![]);
        b.inject_desync();
        let report = compare(&a, &b);
        assert_eq!(report.subsystem.as_deref(), Some("car 0"));
        assert!(
            report.first_field.as_deref().unwrap().starts_with("cars[0].body"),
            "{}",
            report.summary()
        );
        assert!(report.summary().contains("linvel") || report.summary().contains("[1]"));
    }
}
