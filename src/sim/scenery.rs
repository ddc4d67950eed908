//! Trackside scenery: trees, cones, tyre stacks, barriers and advertising boards beside the
//! road. Drawn only: scenery has no collider, takes no part in the race and is never
//! serialized, so no hash or fingerprint sees it, and dressing a track keeps its replays and
//! golden hashes. A track file places items one by one (`scenery`) or in rows along its road
//! (`road.scenery`, laid out in `assets::road::scenery`); the sim carries them to the renderer.
//! May import: serde, sim::validate.

use serde::{Deserialize, Serialize};

use crate::sim::validate::{finite_vec, in_range, SpecError, WORLD_LIMIT};

/// Most scenery items a track may have, placed and generated together.
pub const MAX_SCENERY: usize = 4096;

/// What a scenery item is.
#[derive(Copy, Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum SceneryKind {
    /// A broadleaf tree, about 6.5 m tall.
    Tree,
    /// A pine, about 8 m tall.
    Pine,
    /// A traffic cone, 0.7 m.
    Cone,
    /// A stack of three tyres, 0.75 m.
    Tyres,
    /// A steel guard rail on posts, `length` long.
    Barrier,
    /// An advertising board on two legs, `length` wide.
    Banner,
}

/// One scenery item.
#[derive(Copy, Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneryItem {
    /// What it is.
    pub kind: SceneryKind,
    /// The point of the ground it stands on (m).
    pub position: [f32; 3],
    /// Heading in degrees (0 faces +z, as a grid slot's); a barrier or board runs along it.
    #[serde(default)]
    pub yaw: f32,
    /// Size against the kind's own (0.25 to 4).
    #[serde(default = "one")]
    pub scale: f32,
    /// A barrier's or board's length (m, 0.5 to 50); other kinds ignore it.
    #[serde(default = "default_length")]
    pub length: f32,
}

fn one() -> f32 {
    1.0
}
fn default_length() -> f32 {
    4.0
}

impl SceneryItem {
    /// Checks the fields; errors name them.
    pub fn validate(&self) -> Result<(), SpecError> {
        finite_vec("position", self.position, WORLD_LIMIT)?;
        in_range("yaw", self.yaw, -720.0, 720.0)?;
        in_range("scale", self.scale, 0.25, 4.0)?;
        in_range("length", self.length, 0.5, 50.0)
    }
}

/// Checks a track's scenery: at most [`MAX_SCENERY`] items, each valid. The field is
/// `scenery[i]` (generated rows come after the file's own items).
pub fn validate(items: &[SceneryItem]) -> Result<(), SpecError> {
    if items.len() > MAX_SCENERY {
        return Err(SpecError::new(
            "scenery",
            format!(
                "has {} items placed and generated, at most {MAX_SCENERY}: space the rows wider",
                items.len()
            ),
        ));
    }
    for (i, item) in items.iter().enumerate() {
        item.validate().map_err(|e| e.within(&format!("scenery[{i}]")))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cone() -> SceneryItem {
        SceneryItem {
            kind: SceneryKind::Cone,
            position: [1.0, 0.0, 2.0],
            yaw: 0.0,
            scale: 1.0,
            length: 4.0,
        }
    }

    #[test]
    fn each_bad_field_is_named() {
        assert!(validate(&[cone()]).is_ok());
        let cases = [
            (
                SceneryItem {
                    position: [f32::NAN, 0.0, 0.0],
                    ..cone()
                },
                "scenery[1].position[0]",
            ),
            (
                SceneryItem {
                    position: [0.0, 0.0, 2e4],
                    ..cone()
                },
                "scenery[1].position[2]",
            ),
            (
                SceneryItem {
                    yaw: f32::INFINITY,
                    ..cone()
                },
                "scenery[1].yaw",
            ),
            (SceneryItem { scale: 0.0, ..cone() }, "scenery[1].scale"),
            (SceneryItem { length: 80.0, ..cone() }, "scenery[1].length"),
        ];
        for (bad, field) in cases {
            let e = validate(&[cone(), bad]).unwrap_err();
            assert_eq!(e.field, field, "{e}");
        }
    }

    #[test]
    fn too_many_items_are_refused_with_a_hint() {
        let e = validate(&vec![cone(); MAX_SCENERY + 1]).unwrap_err();
        assert_eq!(e.field, "scenery");
        assert!(e.problem.contains("space the rows wider"), "{e}");
        assert!(validate(&vec![cone(); MAX_SCENERY]).is_ok());
    }
}
