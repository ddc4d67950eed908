//! Named surfaces and the order-independent pair contact table (seed section 3). The table is
//! resolved into a dense symmetric matrix indexed by surface id, so a lookup is one index.
//! May import: serde, sim::validate.

use serde::{Deserialize, Serialize};

use crate::sim::validate::{in_range, len_between, name, SpecError};

/// Most surfaces a table may name.
pub const MAX_SURFACES: usize = 64;

/// Index of a surface in the table.
pub type SurfaceId = u16;

/// Contact properties of a pair of surfaces.
#[derive(Copy, Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Contact {
    /// Friction coefficient `mu` (tyre grip and body friction).
    pub friction: f32,
    /// Restitution of body contacts.
    #[serde(default)]
    pub restitution: f32,
    /// Extra rolling drag on a wheel, as a fraction of its load (sand, grass).
    #[serde(default)]
    pub rolling_drag: f32,
}

/// One row of the table: the contact of surfaces `a` and `b`, in either order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PairContact {
    /// First surface name.
    pub a: String,
    /// Second surface name.
    pub b: String,
    /// Their contact.
    pub contact: Contact,
}

/// The surfaces file: names, a default contact and the pairs that differ from it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceSpec {
    /// Surface names; their order gives their ids.
    pub surfaces: Vec<String>,
    /// Contact of every pair the table does not list.
    pub default: Contact,
    /// Pairs that differ from the default.
    pub pairs: Vec<PairContact>,
}

/// The resolved table.
#[derive(Clone, Debug, PartialEq)]
pub struct SurfaceTable {
    names: Vec<String>,
    matrix: Vec<Contact>,
}

fn check_contact(field: &str, c: &Contact) -> Result<(), SpecError> {
    in_range(&format!("{field}.friction"), c.friction, 0.0, 5.0)?;
    in_range(&format!("{field}.restitution"), c.restitution, 0.0, 1.0)?;
    in_range(&format!("{field}.rolling_drag"), c.rolling_drag, 0.0, 2.0)?;
    Ok(())
}

impl SurfaceSpec {
    /// Validates and resolves the table.
    pub fn resolve(&self) -> Result<SurfaceTable, SpecError> {
        len_between("surfaces", self.surfaces.len(), 1, MAX_SURFACES)?;
        for (i, n) in self.surfaces.iter().enumerate() {
            name(&format!("surfaces[{i}]"), n)?;
            if self.surfaces[..i].contains(n) {
                return Err(SpecError::new(
                    format!("surfaces[{i}]"),
                    format!("{n:?} is listed twice"),
                ));
            }
        }
        check_contact("default", &self.default)?;
        let n = self.surfaces.len();
        let mut table = SurfaceTable {
            names: self.surfaces.clone(),
            matrix: vec![self.default; n * n],
        };
        let mut seen: Vec<(SurfaceId, SurfaceId)> = Vec::new();
        for (i, p) in self.pairs.iter().enumerate() {
            let f = format!("pairs[{i}]");
            let a = table
                .id(&p.a)
                .ok_or_else(|| SpecError::new(format!("{f}.a"), format!("unknown surface {:?}", p.a)))?;
            let b = table
                .id(&p.b)
                .ok_or_else(|| SpecError::new(format!("{f}.b"), format!("unknown surface {:?}", p.b)))?;
            let key = (a.min(b), a.max(b));
            if seen.contains(&key) {
                return Err(SpecError::new(&f, format!("pair {:?}/{:?} is listed twice", p.a, p.b)));
            }
            seen.push(key);
            check_contact(&format!("{f}.contact"), &p.contact)?;
            table.matrix[a as usize * n + b as usize] = p.contact;
            table.matrix[b as usize * n + a as usize] = p.contact;
        }
        Ok(table)
    }
}

impl SurfaceTable {
    /// The id of a named surface.
    pub fn count(&self) -> usize {
        self.names.len()
    }

    /// The id of the surface `name`, if there is one.
    pub fn id(&self, name: &str) -> Option<SurfaceId> {
        self.names.iter().position(|n| n == name).map(|i| i as SurfaceId)
    }

    /// The name of a surface id.
    pub fn name(&self, id: SurfaceId) -> &str {
        self.names.get(id as usize).map(String::as_str).unwrap_or("?")
    }

    /// Contact of two surfaces, in either order. Unknown ids give the first entry's row, which
    /// cannot happen for ids this table handed out.
    pub fn contact(&self, a: SurfaceId, b: SurfaceId) -> Contact {
        let n = self.names.len();
        let (a, b) = ((a as usize).min(n - 1), (b as usize).min(n - 1));
        self.matrix[a * n + b]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> SurfaceSpec {
        SurfaceSpec {
            surfaces: vec!["tyre".into(), "asphalt".into(), "ice".into()],
            default: Contact {
                friction: 0.7,
                restitution: 0.0,
                rolling_drag: 0.0,
            },
            pairs: vec![PairContact {
                a: "asphalt".into(),
                b: "tyre".into(),
                contact: Contact {
                    friction: 1.1,
                    restitution: 0.0,
                    rolling_drag: 0.0,
                },
            }],
        }
    }

    #[test]
    fn pairs_are_order_independent_and_default_fills_the_rest() {
        let t = spec().resolve().unwrap();
        let (tyre, asphalt, ice) = (t.id("tyre").unwrap(), t.id("asphalt").unwrap(), t.id("ice").unwrap());
        assert_eq!(t.contact(tyre, asphalt).friction, 1.1);
        assert_eq!(t.contact(asphalt, tyre).friction, 1.1);
        assert_eq!(t.contact(tyre, ice).friction, 0.7);
    }

    #[test]
    fn unknown_and_duplicate_pairs_are_named() {
        let mut s = spec();
        s.pairs[0].b = "mud".into();
        let e = s.resolve().unwrap_err();
        assert_eq!(e.field, "pairs[0].b");
        let mut s = spec();
        let dup = s.pairs[0].clone();
        s.pairs.push(PairContact {
            a: dup.b.clone(),
            b: dup.a.clone(),
            contact: dup.contact,
        });
        assert_eq!(s.resolve().unwrap_err().field, "pairs[1]");
    }
}
