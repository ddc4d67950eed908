//! Car models: the drawn body of each car and the wheel, as parts (a mesh, a role, a colour)
//! in the car's frame (metres, +z forward, +y up, +x left). The shipped models are binary
//! glTF files in `assets/cars/` (`<car>.glb`, `wheel.glb`, made by
//! `scripts/gen_car_models.py`), compiled into the binary; a directory given with `--assets`
//! may hold models of its own that replace or add to them. Reading glTF (feature `models`, part
//! of `render`) is `load`; without it every car is drawn as its chassis boxes. The physics never sees a model.
//! May import: render::mesh, assets (file caps), gltf, base64, glam, thiserror, std::fs.

#[cfg(feature = "models")]
#[cfg_attr(docsrs, doc(cfg(feature = "models")))]
pub mod load;

use std::collections::BTreeMap;
use std::sync::{Arc, OnceLock};

use glam::Vec3;

use crate::render::mesh::Mesh;

/// What a part of a model is, named by a whole word of its glTF material's name
/// (case-insensitive; `light_front`, `HeadLight.L` and `car_body.001` all count): headlight (or
/// light + front), taillight/brake (or light + rear), paint/body, glass/window/windscreen,
/// rubber/tyre/tire, chrome/metal/rim/alloy; anything else is [`PartRole::Trim`] in the
/// material's base colour.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum PartRole {
    /// The player's colour, glossy.
    Paint,
    /// Windows: dark and glossy.
    Glass,
    /// Tyres.
    Rubber,
    /// Rims, exhausts, bare metal.
    Metal,
    /// Headlights: always lit.
    HeadLight,
    /// Rear lights: lit while the car brakes.
    BrakeLight,
    /// Anything else, in its own colour (bumpers, grilles, plates).
    Trim,
}

impl PartRole {
    /// The role a material's name gives (see [`PartRole`]).
    pub fn of_material(name: Option<&str>) -> PartRole {
        let Some(name) = name else {
            return PartRole::Paint;
        };
        // Whole words only: `trim` is not a `rim`, `car_body.001` is `body`.
        let name = name.to_ascii_lowercase();
        let words: Vec<&str> = name.split(|c: char| !c.is_ascii_alphanumeric()).collect();
        let has = |any: &[&str]| words.iter().any(|w| any.contains(w));
        if has(&["headlight", "headlights", "headlamp"]) || (has(&["light", "lights"]) && has(&["front"])) {
            PartRole::HeadLight
        } else if has(&["taillight", "taillights", "brake", "brakelight"])
            || (has(&["light", "lights"]) && has(&["rear", "tail"]))
        {
            PartRole::BrakeLight
        } else if has(&["paint", "body", "carpaint"]) {
            PartRole::Paint
        } else if has(&["glass", "window", "windows", "windscreen", "windshield"]) {
            PartRole::Glass
        } else if has(&["rubber", "tyre", "tyres", "tire", "tires"]) {
            PartRole::Rubber
        } else if has(&["chrome", "metal", "rim", "rims", "steel", "alloy"]) {
            PartRole::Metal
        } else {
            PartRole::Trim
        }
    }
}

/// One drawn part of a model: its triangles, what it is, and its own colour (sRGB-encoded, as
/// every colour the scene carries; the player's colour replaces it for paint).
#[derive(Clone, Debug, PartialEq)]
pub struct ModelPart {
    /// The triangles, in the model's frame.
    pub mesh: Mesh,
    /// What the part is.
    pub role: PartRole,
    /// Its colour from the file.
    pub color: [f32; 3],
}

/// A car's or the wheel's model.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    /// Parts, one per distinct (role, colour).
    pub parts: Vec<ModelPart>,
    /// The smallest and largest corner of its bounding box.
    pub bounds: (Vec3, Vec3),
}

impl Model {
    /// Triangles in all parts.
    pub fn triangles(&self) -> usize {
        self.parts.iter().map(|p| p.mesh.indices.len() / 3).sum()
    }
}

/// The models a race draws: one per car name, and the wheel every car shares (a unit wheel:
/// radius 1, width 1, axle along x, scaled per wheel).
#[derive(Clone, Debug, Default)]
pub struct Models {
    cars: BTreeMap<String, Arc<Model>>,
    wheel: Option<Arc<Model>>,
}

/// The file stem of the shared wheel model.
pub const WHEEL: &str = "wheel";

impl Models {
    /// No models: every car is drawn as its chassis boxes, every wheel as a cylinder.
    pub fn none() -> Models {
        Models::default()
    }

    /// The model of the car named `car`.
    pub fn car(&self, car: &str) -> Option<&Arc<Model>> {
        self.cars.get(car)
    }

    /// The wheel model.
    pub fn wheel(&self) -> Option<&Arc<Model>> {
        self.wheel.as_ref()
    }

    /// Car names with a model, in name order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.cars.keys().map(String::as_str)
    }

    /// Adds or replaces the model of `name` (`wheel` is the wheel's).
    pub fn insert(&mut self, name: &str, model: Model) {
        if name == WHEEL {
            self.wheel = Some(Arc::new(model));
        } else {
            self.cars.insert(name.to_string(), Arc::new(model));
        }
    }

    /// The models compiled into the binary, read once per process. Without the feature
    /// `models` (no glTF reader; `render` includes it) there are none.
    pub fn shipped() -> &'static Models {
        static SHIPPED: OnceLock<Models> = OnceLock::new();
        SHIPPED.get_or_init(|| {
            #[cfg(feature = "models")]
            {
                // The shipped files are checked by the tests; a broken one would be a build bug,
                // drawn as boxes rather than stopping a race.
                load::shipped().unwrap_or_else(|e| {
                    tracing::error!("shipped car models: {e}");
                    Models::none()
                })
            }
            #[cfg(not(feature = "models"))]
            {
                Models::none()
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn material_names_give_roles() {
        assert_eq!(PartRole::of_material(Some("Paint")), PartRole::Paint);
        assert_eq!(PartRole::of_material(Some("car_body.001")), PartRole::Paint);
        assert_eq!(PartRole::of_material(Some("light_rear")), PartRole::BrakeLight);
        assert_eq!(PartRole::of_material(Some("HeadLight_L")), PartRole::HeadLight);
        assert_eq!(PartRole::of_material(Some("tyre")), PartRole::Rubber);
        assert_eq!(PartRole::of_material(Some("windows")), PartRole::Glass);
        assert_eq!(PartRole::of_material(Some("chrome")), PartRole::Metal);
        assert_eq!(PartRole::of_material(Some("plate")), PartRole::Trim);
        assert_eq!(PartRole::of_material(Some("trim")), PartRole::Trim, "not a rim");
        assert_eq!(PartRole::of_material(Some("Rim.002")), PartRole::Metal);
        assert_eq!(PartRole::of_material(Some("rear lights")), PartRole::BrakeLight);
        assert_eq!(
            PartRole::of_material(None),
            PartRole::Paint,
            "an unnamed material is paint"
        );
    }
}
