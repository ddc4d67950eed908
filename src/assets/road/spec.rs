//! The `road:` section of a track file: a centre line of control points (position with the
//! road's height, width, banking), what lies beside it (kerbs, run-off, walls, embankments),
//! where the gates, the finish and the grid go, and rows of scenery. Positions along the road are given in
//! control-point units: `at: 4.5` is halfway from point 4 to point 5; `lockrace track check`
//! prints each point's distance in metres. Pure data and its validation.
//! May import: serde, sim::validate, sim::track (limits), sim::scenery (kinds).

use serde::{Deserialize, Serialize};

use crate::sim::scenery::SceneryKind;
use crate::sim::track::WORLD_LIMIT;
use crate::sim::validate::{finite_vec, in_range, len_between, SpecError};

/// Most control points of a road.
pub const MAX_POINTS: usize = 512;
/// Most ranges of one kind (run-off, walls, bridges) and most gates.
pub const MAX_RANGES: usize = 64;
/// Narrowest and widest road (m).
pub const WIDTH_RANGE: (f32, f32) = (6.0, 40.0);
/// Steepest banking (degrees).
pub const MAX_BANK_DEG: f32 = 35.0;
/// Highest road above the ground (m).
pub const MAX_HEIGHT: f32 = 200.0;
/// Nearest two consecutive control points may be (m).
pub const MIN_POINT_SPACING: f32 = 2.0;
/// Longest road, measured along its control points (m): it bounds the samples (one per 2 m),
/// so the checks (pairs of samples) and the meshes (at most 65,536 vertices each) stay small.
pub const MAX_LENGTH: f32 = 5_000.0;
/// Shortest road (m): room for gates away from the finish and a racing line of 10 points.
pub const MIN_LENGTH: f32 = 100.0;

/// A road built from its centre line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoadSpec {
    /// A loop (the last point joins the first) or a point-to-point stage.
    #[serde(default = "yes")]
    pub closed: bool,
    /// Control points the centre line passes through, in driving order.
    pub points: Vec<RoadPoint>,
    /// Surface of the road itself.
    #[serde(default = "asphalt")]
    pub surface: String,
    /// Colour of the road (linear RGB 0..1).
    #[serde(default = "asphalt_colour")]
    pub colour: [f32; 3],
    /// Stretches of road of another surface (a gravel stage's tarmac sections).
    #[serde(default)]
    pub sections: Vec<Section>,
    /// Kerbs: where the centre line bends tighter than `radius`, a striped kerb of `width` on
    /// both edges. Elsewhere that band is road.
    #[serde(default)]
    pub kerbs: KerbSpec,
    /// Run-off areas beside the road.
    #[serde(default)]
    pub runoff: Vec<Runoff>,
    /// Walls beside the road (outside any run-off).
    #[serde(default)]
    pub walls: Vec<Wall>,
    /// Stretches with no embankment under them (bridges: what passes below stays clear).
    #[serde(default)]
    pub bridges: Vec<Span>,
    /// Embankment from a raised road's edge down to the ground: its surface and colour.
    #[serde(default)]
    pub embankment: Strip,
    /// Checkpoint gates, in control-point units along the road, increasing (or none, when the
    /// track file lists its `checkpoints` itself).
    #[serde(default)]
    pub gates: Vec<f32>,
    /// The finish line (control-point units); default the first point of a loop, the last of
    /// a stage.
    #[serde(default)]
    pub finish: Option<f32>,
    /// Where a stage's start line is (control-point units); the grid lines up behind it.
    /// Loops start at the finish.
    #[serde(default)]
    pub start: Option<f32>,
    /// Start-grid slots, two abreast and staggered, behind the start.
    #[serde(default = "default_grid")]
    pub grid: u8,
    /// Rows of scenery beside the road (trees, tyre walls, barriers, boards); the tyre walls
    /// and barriers are solid (see `sim::scenery`).
    #[serde(default)]
    pub scenery: Vec<SceneryRow>,
}

/// A row of scenery beside the road: one item every `every` metres along the centre line,
/// `offset` metres out from the road's outer edge (kerb and run-off included). Drawn only
/// (`sim::scenery`): items that would stand on the road elsewhere (a hairpin, a crossing) or
/// on a bridge are left out.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneryRow {
    /// What stands in the row.
    pub kind: SceneryKind,
    /// Where along the road; absent, all of it.
    #[serde(default)]
    pub span: Option<Span>,
    /// Which edge.
    #[serde(default = "both")]
    pub side: Side,
    /// Distance out from the road's outer edge (m).
    pub offset: f32,
    /// Distance between two items along the centre line (m).
    pub every: f32,
    /// Only on the outside of bends tighter than this radius (m), where a car leaves the road;
    /// 0 puts the row on straights and bends alike.
    #[serde(default)]
    pub outside_of_bends: f32,
    /// Each item up to this much further out, varying from item to item (a wood, not a
    /// hedge) (m).
    #[serde(default)]
    pub scatter: f32,
    /// Size against the kind's own.
    #[serde(default = "one")]
    pub scale: f32,
}

/// One control point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoadPoint {
    /// Where the centre of the road's surface is (m); `y` is its height above the ground.
    pub position: [f32; 3],
    /// Road width here (m), kerbs not counted.
    #[serde(default = "default_width")]
    pub width: f32,
    /// Banking here (degrees): positive raises the outside of the bend the road takes here,
    /// negative is off-camber.
    #[serde(default)]
    pub bank_deg: f32,
}

/// Kerbs on both edges of tight bends.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KerbSpec {
    /// Bends of a smaller radius than this get kerbs (m); 0 puts none anywhere.
    #[serde(default = "default_kerb_radius")]
    pub radius: f32,
    /// Width of the kerb band on each edge (m).
    #[serde(default = "default_kerb_width")]
    pub width: f32,
}

impl Default for KerbSpec {
    fn default() -> Self {
        KerbSpec {
            radius: default_kerb_radius(),
            width: default_kerb_width(),
        }
    }
}

/// Which edge of the road, looking along the driving direction.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Side {
    /// The left edge.
    Left,
    /// The right edge.
    Right,
    /// Both edges.
    Both,
}

impl Side {
    /// Whether the range covers the left (`true`) or right (`false`) edge.
    pub fn covers(self, left: bool) -> bool {
        matches!(
            (self, left),
            (Side::Both, _) | (Side::Left, true) | (Side::Right, false)
        )
    }
}

/// A stretch of road in control-point units; `from > to` on a loop wraps past the first point.
#[derive(Copy, Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Span {
    /// Where it begins.
    pub from: f32,
    /// Where it ends.
    pub to: f32,
}

impl Span {
    /// Whether control-point position `t` lies in the span.
    pub fn contains(&self, t: f32) -> bool {
        if self.from <= self.to {
            t >= self.from && t <= self.to
        } else {
            t >= self.from || t <= self.to
        }
    }
}

/// A surface and colour for a generated strip.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Strip {
    /// Surface name.
    pub surface: String,
    /// Colour (linear RGB 0..1).
    pub colour: [f32; 3],
}

impl Default for Strip {
    fn default() -> Self {
        Strip {
            surface: "grass".into(),
            colour: [0.22, 0.45, 0.17],
        }
    }
}

/// A stretch of road of another surface.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Section {
    /// Where along the road.
    pub span: Span,
    /// What it is made of.
    pub strip: Strip,
}

/// A run-off area beside the road.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Runoff {
    /// Where along the road.
    pub span: Span,
    /// Which edge.
    pub side: Side,
    /// How wide (m).
    pub width: f32,
    /// What it is made of.
    pub strip: Strip,
}

/// A wall beside the road.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wall {
    /// Where along the road.
    pub span: Span,
    /// Which edge.
    pub side: Side,
    /// Height (m).
    #[serde(default = "default_wall_height")]
    pub height: f32,
}

fn yes() -> bool {
    true
}
fn both() -> Side {
    Side::Both
}
fn one() -> f32 {
    1.0
}
fn asphalt() -> String {
    "asphalt".into()
}
fn asphalt_colour() -> [f32; 3] {
    [0.2, 0.2, 0.22]
}
fn default_grid() -> u8 {
    16
}
fn default_width() -> f32 {
    12.0
}
fn default_kerb_radius() -> f32 {
    60.0
}
fn default_kerb_width() -> f32 {
    1.2
}
fn default_wall_height() -> f32 {
    1.0
}

impl RoadSpec {
    /// The largest control-point position a place along the road may have.
    pub fn end(&self) -> f32 {
        if self.closed {
            self.points.len() as f32
        } else {
            (self.points.len() - 1) as f32
        }
    }

    /// Checks the fields on their own (the generated road is checked once built: crossings,
    /// the grid's room). `known` says whether a surface name exists. Errors name the field.
    pub fn validate(&self, known: &dyn Fn(&str) -> bool) -> Result<(), SpecError> {
        let surface = |field: String, s: &str| {
            if known(s) {
                Ok(())
            } else {
                Err(SpecError::new(field, format!("unknown surface {s:?}")))
            }
        };
        let colour = |field: &str, c: [f32; 3]| -> Result<(), SpecError> {
            for (k, v) in c.iter().enumerate() {
                in_range(&format!("{field}[{k}]"), *v, 0.0, 1.0)?;
            }
            Ok(())
        };
        len_between("points", self.points.len(), 4, MAX_POINTS)?;
        for (i, p) in self.points.iter().enumerate() {
            let f = format!("points[{i}]");
            finite_vec(&format!("{f}.position"), p.position, WORLD_LIMIT * 0.9)?;
            in_range(&format!("{f}.position[1]"), p.position[1], 0.0, MAX_HEIGHT)?;
            in_range(&format!("{f}.width"), p.width, WIDTH_RANGE.0, WIDTH_RANGE.1)?;
            in_range(&format!("{f}.bank_deg"), p.bank_deg, -MAX_BANK_DEG, MAX_BANK_DEG)?;
        }
        let n = self.points.len();
        let pairs = if self.closed { n } else { n - 1 };
        for i in 0..pairs {
            let (a, b) = (&self.points[i], &self.points[(i + 1) % n]);
            let gap = glam::Vec3::from(a.position).distance(glam::Vec3::from(b.position));
            if gap < MIN_POINT_SPACING {
                return Err(SpecError::new(
                    format!("points[{}]", (i + 1) % n),
                    format!(
                        "is {gap:.2} m from points[{i}]; control points must be at least {MIN_POINT_SPACING} m apart"
                    ),
                ));
            }
        }
        let length: f32 = (0..pairs)
            .map(|i| {
                glam::Vec3::from(self.points[i].position).distance(glam::Vec3::from(self.points[(i + 1) % n].position))
            })
            .sum();
        if length < MIN_LENGTH {
            return Err(SpecError::new(
                "points",
                format!("the road is {length:.0} m long through its points; at least {MIN_LENGTH} m"),
            ));
        }
        if length > MAX_LENGTH {
            return Err(SpecError::new(
                "points",
                format!("the road is {length:.0} m long through its points; at most {MAX_LENGTH} m"),
            ));
        }
        surface("surface".into(), &self.surface)?;
        colour("colour", self.colour)?;
        in_range("kerbs.radius", self.kerbs.radius, 0.0, 1000.0)?;
        in_range("kerbs.width", self.kerbs.width, 0.3, 4.0)?;
        surface("embankment.surface".into(), &self.embankment.surface)?;
        colour("embankment.colour", self.embankment.colour)?;
        let end = self.end();
        let place = |field: &str, t: f32| in_range(field, t, 0.0, end);
        let span = |field: &str, s: &Span| -> Result<(), SpecError> {
            place(&format!("{field}.span.from"), s.from)?;
            place(&format!("{field}.span.to"), s.to)?;
            if !self.closed && s.from > s.to {
                return Err(SpecError::new(
                    format!("{field}.span"),
                    "from is after to; only a loop's spans may wrap past its first point",
                ));
            }
            Ok(())
        };
        len_between("sections", self.sections.len(), 0, MAX_RANGES)?;
        for (i, r) in self.sections.iter().enumerate() {
            let f = format!("sections[{i}]");
            span(&f, &r.span)?;
            surface(format!("{f}.strip.surface"), &r.strip.surface)?;
            colour(&format!("{f}.strip.colour"), r.strip.colour)?;
        }
        len_between("runoff", self.runoff.len(), 0, MAX_RANGES)?;
        for (i, r) in self.runoff.iter().enumerate() {
            let f = format!("runoff[{i}]");
            span(&f, &r.span)?;
            in_range(&format!("{f}.width"), r.width, 0.5, 100.0)?;
            surface(format!("{f}.strip.surface"), &r.strip.surface)?;
            colour(&format!("{f}.strip.colour"), r.strip.colour)?;
        }
        len_between("walls", self.walls.len(), 0, MAX_RANGES)?;
        for (i, w) in self.walls.iter().enumerate() {
            let f = format!("walls[{i}]");
            span(&f, &w.span)?;
            in_range(&format!("{f}.height"), w.height, 0.2, 10.0)?;
        }
        len_between("bridges", self.bridges.len(), 0, MAX_RANGES)?;
        for (i, b) in self.bridges.iter().enumerate() {
            span(&format!("bridges[{i}]"), b)?;
        }
        len_between("gates", self.gates.len(), 0, MAX_RANGES)?;
        for (i, g) in self.gates.iter().enumerate() {
            place(&format!("gates[{i}]"), *g)?;
            if i > 0 && *g <= self.gates[i - 1] {
                return Err(SpecError::new(
                    format!("gates[{i}]"),
                    "gates must come in driving order (each after the one before)",
                ));
            }
        }
        if let Some(f) = self.finish {
            place("finish", f)?;
        }
        if let Some(s) = self.start {
            place("start", s)?;
            if self.closed {
                return Err(SpecError::new(
                    "start",
                    "a loop starts at its finish; give start only on a stage",
                ));
            }
        }
        len_between("scenery", self.scenery.len(), 0, MAX_RANGES)?;
        for (i, row) in self.scenery.iter().enumerate() {
            let f = format!("scenery[{i}]");
            if let Some(s) = &row.span {
                span(&f, s)?;
            }
            in_range(&format!("{f}.offset"), row.offset, 0.0, 200.0)?;
            in_range(&format!("{f}.every"), row.every, 0.5, 500.0)?;
            in_range(&format!("{f}.outside_of_bends"), row.outside_of_bends, 0.0, 1000.0)?;
            in_range(&format!("{f}.scatter"), row.scatter, 0.0, 200.0)?;
            in_range(&format!("{f}.scale"), row.scale, 0.25, 4.0)?;
        }
        if self.grid == 0 || self.grid as usize > crate::sim::track::MAX_GRID {
            return Err(SpecError::new(
                "grid",
                format!("must be between 1 and {}", crate::sim::track::MAX_GRID),
            ));
        }
        Ok(())
    }
}
