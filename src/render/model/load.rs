//! Reading glTF 2.0 car models: binary `.glb`, or `.gltf` JSON whose buffers are embedded as
//! base64 data URIs (no external files, no textures: the shader shades by material). Every
//! size is capped before it is used: the file, the nodes walked, the vertices and triangles;
//! every accessor's range is checked against its buffer with checked arithmetic before it is
//! read, so a truncated, spoofed or huge file is a clear [`ModelError`], never a panic.
//! May import: render::model, render::mesh, assets (MAX_FILES), gltf, base64,
//! glam, thiserror, std::fs.

use std::io::Read;
use std::path::{Path, PathBuf};

use base64::Engine as _;
use glam::{Mat3, Mat4, Vec3};
use gltf::accessor::{DataType, Dimensions};
use gltf::mesh::{Mode, Semantic};
use thiserror::Error;

use crate::render::mesh::{Mesh, Vertex};
use crate::render::model::{Model, ModelPart, Models, PartRole};

/// Largest model file (bytes).
pub const MAX_MODEL_BYTES: u64 = 8 * 1024 * 1024;
/// Most vertices in one model, after its nodes are applied.
pub const MAX_VERTICES: usize = 200_000;
/// Most triangles in one model.
pub const MAX_TRIANGLES: usize = 100_000;
/// Most nodes walked in one model (a node used by several parents counts each time).
pub const MAX_NODES: usize = 1024;
/// Deepest node nesting.
pub const MAX_DEPTH: usize = 32;
/// Most parts (distinct role and colour) in one model.
pub const MAX_PARTS: usize = 64;
/// The largest a model may be along any axis (metres): a car model in centimetres is 100
/// times too big, and is refused with a hint rather than drawn over the whole track.
pub const MAX_EXTENT: f32 = 20.0;

/// The shipped models, compiled into the binary: (file stem, bytes); `wheel` is the wheel.
use crate::assets::embedded::CAR_MODELS as SHIPPED;

/// Why a model file could not be used: the file and the problem.
#[derive(Debug, Error)]
#[error("{file}: {problem}")]
pub struct ModelError {
    /// The file (a path, or `embedded:<name>.glb`).
    pub file: String,
    /// What is wrong with it.
    pub problem: ModelProblem,
}

/// What is wrong with a model file.
#[derive(Debug, Error)]
pub enum ModelProblem {
    /// It could not be read.
    #[error("cannot read: {0}")]
    Io(std::io::Error),
    /// It is over [`MAX_MODEL_BYTES`].
    #[error("more than the {MAX_MODEL_BYTES}-byte limit for a model file")]
    TooLarge,
    /// A binary glTF header that is cut short or names a length it does not have.
    #[error("binary glTF header: {0}")]
    Header(String),
    /// Not glTF 2.0, or glTF that breaks the format's rules.
    #[error("not valid glTF 2.0: {0}")]
    Gltf(String),
    /// A buffer in another file, which the renderer does not read.
    #[error("buffer {0} is in another file ({1}); pack the model as one .glb")]
    ExternalBuffer(usize, String),
    /// A buffer holds fewer bytes than it declares, or a data URI that is not base64.
    #[error("buffer {0}: {1}")]
    Buffer(usize, String),
    /// A primitive the renderer cannot draw, or whose data does not fit its buffer.
    #[error("mesh {mesh} primitive {primitive}: {problem}")]
    Primitive {
        /// The mesh's index.
        mesh: usize,
        /// The primitive's index in it.
        primitive: usize,
        /// The problem.
        problem: String,
    },
    /// Nodes nested deeper than [`MAX_DEPTH`] (or a cycle).
    #[error("nodes nest deeper than {MAX_DEPTH}")]
    TooDeep,
    /// More model files in one directory than the asset limit.
    #[error("more than {} model files", crate::assets::MAX_FILES)]
    TooManyFiles,
    /// More than [`MAX_NODES`] nodes walked.
    #[error("more than {MAX_NODES} nodes")]
    TooManyNodes,
    /// More than [`MAX_VERTICES`] vertices or [`MAX_TRIANGLES`] triangles.
    #[error("{0} {1}: more than the limit of {2}")]
    TooBig(usize, &'static str, usize),
    /// More than [`MAX_PARTS`] distinct parts.
    #[error("more than {MAX_PARTS} parts (distinct materials)")]
    TooManyParts,
    /// A position or a node transform that is not a finite number.
    #[error("a vertex or node transform is not a finite number")]
    NotFinite,
    /// No triangles at all in the default scene.
    #[error("no triangles in the scene")]
    Empty,
    /// Larger than [`MAX_EXTENT`] along an axis.
    #[error("{0:.1} m across: more than {MAX_EXTENT} m (glTF is in metres; was it exported in centimetres?)")]
    Extent(f32),
}

// By hand rather than `#[from]`: the message above names the cause, so `source()` must not
// return it too (printed as a chain, it would be said twice).
impl From<std::io::Error> for ModelProblem {
    fn from(e: std::io::Error) -> Self {
        ModelProblem::Io(e)
    }
}

/// The shipped models (see [`Models::shipped`]).
pub fn shipped() -> Result<Models, ModelError> {
    let mut models = Models::none();
    for (name, bytes) in SHIPPED {
        models.insert(name, parse(&format!("embedded:{name}.glb"), bytes)?);
    }
    Ok(models)
}

/// The shipped models, then every `*.glb` and `*.gltf` in `dir/cars/` (when it exists),
/// each replacing the shipped model of its file stem (`wheel` is the wheel).
pub fn with_dir(dir: &Path) -> Result<Models, ModelError> {
    let mut models = shipped()?;
    let cars = dir.join("cars");
    if !cars.is_dir() {
        return Ok(models);
    }
    let fail = |problem| ModelError {
        file: cars.display().to_string(),
        problem,
    };
    let mut files: Vec<PathBuf> = Vec::new();
    for entry in std::fs::read_dir(&cars).map_err(|e| fail(ModelProblem::Io(e)))? {
        let path = entry.map_err(|e| fail(ModelProblem::Io(e)))?.path();
        if path.extension().is_some_and(|e| e == "glb" || e == "gltf") {
            files.push(path);
            if files.len() > crate::assets::MAX_FILES {
                return Err(fail(ModelProblem::TooManyFiles));
            }
        }
    }
    files.sort();
    for path in files {
        let Some(stem) = path.file_stem().and_then(|s| s.to_str()) else {
            continue;
        };
        models.insert(stem, read(&path)?);
    }
    Ok(models)
}

/// Reads and checks one model file.
pub fn read(path: &Path) -> Result<Model, ModelError> {
    let file = path.display().to_string();
    let fail = |problem| ModelError {
        file: file.clone(),
        problem,
    };
    let handle = std::fs::File::open(path).map_err(|e| fail(ModelProblem::Io(e)))?;
    // Read at most one byte past the cap, so a file that grows while it is read is still caught.
    let mut bytes = Vec::new();
    handle
        .take(MAX_MODEL_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| fail(ModelProblem::Io(e)))?;
    if bytes.len() as u64 > MAX_MODEL_BYTES {
        return Err(fail(ModelProblem::TooLarge));
    }
    parse(&file, &bytes)
}

/// Parses and checks a model from its bytes; `file` names it in errors.
pub fn parse(file: &str, bytes: &[u8]) -> Result<Model, ModelError> {
    parse_model(bytes).map_err(|problem| ModelError {
        file: file.to_string(),
        problem,
    })
}

fn parse_model(bytes: &[u8]) -> Result<Model, ModelProblem> {
    if bytes.len() as u64 > MAX_MODEL_BYTES {
        return Err(ModelProblem::TooLarge);
    }
    check_glb_header(bytes)?;
    check_position_accessors(bytes)?;
    let gltf = gltf::Gltf::from_slice(bytes).map_err(|e| ModelProblem::Gltf(e.to_string()))?;
    let buffers = buffer_data(&gltf)?;
    let document = &gltf.document;
    let scene = document
        .default_scene()
        .or_else(|| document.scenes().next())
        .ok_or(ModelProblem::Empty)?;
    let mut walk = Walk {
        buffers: &buffers,
        parts: Vec::new(),
        nodes: 0,
        vertices: 0,
        triangles: 0,
    };
    for node in scene.nodes() {
        walk.node(&node, Mat4::IDENTITY, 0)?;
    }
    let parts: Vec<ModelPart> = walk.parts.into_iter().filter(|p| !p.mesh.indices.is_empty()).collect();
    if parts.is_empty() {
        return Err(ModelProblem::Empty);
    }
    let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for v in parts.iter().flat_map(|p| &p.mesh.vertices) {
        lo = lo.min(Vec3::from(v.position));
        hi = hi.max(Vec3::from(v.position));
    }
    let extent = (hi - lo).max_element();
    if extent > MAX_EXTENT {
        return Err(ModelProblem::Extent(extent));
    }
    Ok(Model {
        parts,
        bounds: (lo, hi),
    })
}

/// gltf's binary reader subtracts the header's size from the length it names, so a length
/// under 12 would overflow there: refuse it first, with the other header facts.
fn check_glb_header(bytes: &[u8]) -> Result<(), ModelProblem> {
    if !bytes.starts_with(b"glTF") {
        return Ok(());
    }
    let Some(header) = bytes.get(..12) else {
        return Err(ModelProblem::Header(format!("{} bytes, a header is 12", bytes.len())));
    };
    let word = |i: usize| u32::from_le_bytes([header[i], header[i + 1], header[i + 2], header[i + 3]]);
    let (version, length) = (word(4), word(8) as usize);
    if version != 2 {
        return Err(ModelProblem::Header(format!("version {version}, not 2")));
    }
    if length < 20 || length > bytes.len() {
        return Err(ModelProblem::Header(format!(
            "it names {length} bytes, the file has {} (and a JSON chunk needs at least 20)",
            bytes.len()
        )));
    }
    Ok(())
}

/// gltf-json's own validation indexes the accessor list with a primitive's POSITION
/// accessor unchecked (a file naming an accessor it lacks panics there, found by the
/// `car_model` fuzz target): read the JSON once here and refuse such a reference first.
fn check_position_accessors(bytes: &[u8]) -> Result<(), ModelProblem> {
    let json = if bytes.starts_with(b"glTF") {
        // The header is checked: 12 bytes, then the first chunk's length and type.
        let length = bytes
            .get(12..16)
            .map(|w| u32::from_le_bytes([w[0], w[1], w[2], w[3]]) as usize)
            .unwrap_or(0);
        bytes
            .get(20..20usize.saturating_add(length))
            .ok_or_else(|| ModelProblem::Header(format!("a JSON chunk of {length} bytes runs past the file")))?
    } else {
        bytes
    };
    let root = gltf::json::Root::from_slice(json).map_err(|e| ModelProblem::Gltf(e.to_string()))?;
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, primitive) in mesh.primitives.iter().enumerate() {
            for accessor in primitive.attributes.values() {
                if accessor.value() >= root.accessors.len() {
                    return Err(ModelProblem::Primitive {
                        mesh: m,
                        primitive: p,
                        problem: format!(
                            "an attribute names accessor {}, the file has {}",
                            accessor.value(),
                            root.accessors.len()
                        ),
                    });
                }
            }
        }
    }
    Ok(())
}

/// Every buffer's bytes, each at least as long as it declares.
fn buffer_data(gltf: &gltf::Gltf) -> Result<Vec<Vec<u8>>, ModelProblem> {
    let mut out = Vec::new();
    for buffer in gltf.document.buffers() {
        let index = buffer.index();
        let data = match buffer.source() {
            gltf::buffer::Source::Bin => gltf
                .blob
                .clone()
                .ok_or_else(|| ModelProblem::Buffer(index, "names the binary chunk, which the file lacks".into()))?,
            gltf::buffer::Source::Uri(uri) => {
                let Some((_, payload)) = uri.strip_prefix("data:").and_then(|rest| rest.split_once(";base64,")) else {
                    let shown: String = uri.chars().take(60).collect();
                    return Err(ModelProblem::ExternalBuffer(index, shown));
                };
                base64::engine::general_purpose::STANDARD
                    .decode(payload)
                    .map_err(|e| ModelProblem::Buffer(index, format!("data URI: {e}")))?
            }
        };
        if data.len() < buffer.length() {
            return Err(ModelProblem::Buffer(
                index,
                format!("declares {} bytes, holds {}", buffer.length(), data.len()),
            ));
        }
        out.push(data);
    }
    Ok(out)
}

struct Walk<'b> {
    buffers: &'b [Vec<u8>],
    parts: Vec<ModelPart>,
    nodes: usize,
    vertices: usize,
    triangles: usize,
}

impl Walk<'_> {
    fn node(&mut self, node: &gltf::Node, parent: Mat4, depth: usize) -> Result<(), ModelProblem> {
        if depth >= MAX_DEPTH {
            return Err(ModelProblem::TooDeep);
        }
        self.nodes += 1;
        if self.nodes > MAX_NODES {
            return Err(ModelProblem::TooManyNodes);
        }
        let local = Mat4::from_cols_array_2d(&node.transform().matrix());
        let world = parent * local;
        if !world.is_finite() {
            return Err(ModelProblem::NotFinite);
        }
        if let Some(mesh) = node.mesh() {
            for primitive in mesh.primitives() {
                let fail = |problem: String| ModelProblem::Primitive {
                    mesh: mesh.index(),
                    primitive: primitive.index(),
                    problem,
                };
                self.primitive(&primitive, world).map_err(|e| match e {
                    Bad::Problem(p) => p,
                    Bad::Primitive(s) => fail(s),
                })?;
            }
        }
        for child in node.children() {
            self.node(&child, world, depth + 1)?;
        }
        Ok(())
    }

    fn primitive(&mut self, primitive: &gltf::Primitive, world: Mat4) -> Result<(), Bad> {
        if primitive.mode() != Mode::Triangles {
            return Err(Bad::Primitive(format!(
                "mode {:?}; only triangles are drawn",
                primitive.mode()
            )));
        }
        let positions = primitive
            .get(&Semantic::Positions)
            .ok_or_else(|| Bad::Primitive("no POSITION attribute".into()))?;
        let count = check_accessor(&positions, self.buffers, &[DataType::F32], Dimensions::Vec3, "POSITION")?;
        let normals = match primitive.get(&Semantic::Normals) {
            Some(n) => {
                let c = check_accessor(&n, self.buffers, &[DataType::F32], Dimensions::Vec3, "NORMAL")?;
                if c != count {
                    return Err(Bad::Primitive(format!("{c} normals for {count} positions")));
                }
                true
            }
            None => false,
        };
        if let Some(indices) = primitive.indices() {
            check_accessor(
                &indices,
                self.buffers,
                &[DataType::U8, DataType::U16, DataType::U32],
                Dimensions::Scalar,
                "indices",
            )?;
        }
        let reader = primitive.reader(|b| self.buffers.get(b.index()).map(Vec::as_slice));
        let read_failed = || Bad::Primitive("its data lies outside its buffer".into());
        let points: Vec<Vec3> = reader
            .read_positions()
            .ok_or_else(read_failed)?
            .map(Vec3::from)
            .collect();
        if points.iter().any(|p| !p.is_finite()) {
            return Err(Bad::Problem(ModelProblem::NotFinite));
        }
        let order: Vec<u32> = match reader.read_indices() {
            Some(i) => i.into_u32().collect(),
            None => (0..count as u32).collect(),
        };
        if !order.len().is_multiple_of(3) {
            return Err(Bad::Primitive(format!("{} indices, not a multiple of 3", order.len())));
        }
        if let Some(bad) = order.iter().find(|i| **i as usize >= count) {
            return Err(Bad::Primitive(format!("index {bad} past its {count} vertices")));
        }
        let given: Option<Vec<Vec3>> = if normals {
            Some(reader.read_normals().ok_or_else(read_failed)?.map(Vec3::from).collect())
        } else {
            None
        };
        let material = primitive.material();
        let double_sided = material.double_sided();
        let triangles = order.len() / 3 * if double_sided { 2 } else { 1 };
        self.triangles += triangles;
        if self.triangles > MAX_TRIANGLES {
            return Err(Bad::Problem(ModelProblem::TooBig(
                self.triangles,
                "triangles",
                MAX_TRIANGLES,
            )));
        }
        self.vertices += if normals { count } else { order.len() };
        if self.vertices > MAX_VERTICES {
            return Err(Bad::Problem(ModelProblem::TooBig(
                self.vertices,
                "vertices",
                MAX_VERTICES,
            )));
        }
        let role = PartRole::of_material(material.name());
        let [r, g, b, _] = material.pbr_metallic_roughness().base_color_factor();
        // glTF colours are linear; the scene's are sRGB-encoded.
        let color = [encode(r), encode(g), encode(b)];
        let part = self.part(role, color)?;
        // A mirroring transform turns the winding around; normals take the inverse transpose.
        let mirrored = world.determinant() < 0.0;
        let normal_matrix = Mat3::from_mat4(world).inverse().transpose();
        let place = |p: Vec3| -> [f32; 3] { world.transform_point3(p).into() };
        match &given {
            Some(normals) => {
                let base = part.vertices.len() as u32;
                for (p, n) in points.iter().zip(normals) {
                    part.vertices.push(Vertex {
                        position: place(*p),
                        normal: (normal_matrix * *n).normalize_or_zero().into(),
                    });
                }
                for t in order.chunks_exact(3) {
                    push_triangle(part, [base + t[0], base + t[1], base + t[2]], mirrored, double_sided);
                }
            }
            // No normals given: every triangle gets its own vertices and its face's normal.
            None => {
                for t in order.chunks_exact(3) {
                    let mut corners = [
                        place(points[t[0] as usize]),
                        place(points[t[1] as usize]),
                        place(points[t[2] as usize]),
                    ];
                    if mirrored {
                        corners.swap(1, 2);
                    }
                    let [a, b, c] = corners.map(Vec3::from);
                    let normal: [f32; 3] = (b - a).cross(c - a).normalize_or_zero().into();
                    let base = part.vertices.len() as u32;
                    part.vertices
                        .extend(corners.map(|position| Vertex { position, normal }));
                    push_triangle(part, [base, base + 1, base + 2], false, double_sided);
                }
            }
        }
        Ok(())
    }

    fn part(&mut self, role: PartRole, color: [f32; 3]) -> Result<&mut Mesh, Bad> {
        let at = match self.parts.iter().position(|p| p.role == role && p.color == color) {
            Some(at) => at,
            None => {
                if self.parts.len() >= MAX_PARTS {
                    return Err(Bad::Problem(ModelProblem::TooManyParts));
                }
                self.parts.push(ModelPart {
                    mesh: Mesh::default(),
                    role,
                    color,
                });
                self.parts.len() - 1
            }
        };
        Ok(&mut self.parts[at].mesh)
    }
}

/// A problem of the whole model, or of the primitive being read (which gets its place added).
enum Bad {
    Problem(ModelProblem),
    Primitive(String),
}

/// Checks an accessor's type and that every byte it reads lies inside its buffer view and
/// buffer (the gltf crate's reader would subtract and multiply unchecked); returns its count.
fn check_accessor(
    accessor: &gltf::Accessor,
    buffers: &[Vec<u8>],
    types: &[DataType],
    dimensions: Dimensions,
    what: &str,
) -> Result<usize, Bad> {
    let bad = |s: String| Err(Bad::Primitive(format!("{what}: {s}")));
    if !types.contains(&accessor.data_type()) || accessor.dimensions() != dimensions || accessor.normalized() {
        return bad(format!(
            "{:?} {:?}{} is not a type the renderer reads",
            accessor.data_type(),
            accessor.dimensions(),
            if accessor.normalized() { " (normalized)" } else { "" }
        ));
    }
    if accessor.sparse().is_some() {
        return bad("sparse accessors are not read".into());
    }
    let Some(view) = accessor.view() else {
        return bad("no buffer view".into());
    };
    let count = accessor.count();
    if count == 0 || count > MAX_VERTICES * 3 {
        return bad(format!("{count} elements"));
    }
    let size = accessor.size();
    let stride = view.stride().unwrap_or(size);
    if stride < size {
        return bad(format!("stride {stride} under the element size {size}"));
    }
    let view_end = view.offset().checked_add(view.length());
    let buffer_len = buffers.get(view.buffer().index()).map_or(0, Vec::len);
    if view_end.is_none_or(|end| end > buffer_len) {
        return bad("its buffer view runs past its buffer".into());
    }
    let read_end = stride
        .checked_mul(count - 1)
        .and_then(|n| n.checked_add(size))
        .and_then(|n| n.checked_add(accessor.offset()));
    if read_end.is_none_or(|end| end > view.length()) {
        return bad("it reads past its buffer view".into());
    }
    Ok(count)
}

/// One triangle, its winding turned around under a mirroring transform, and its back as well
/// when the material is double-sided.
fn push_triangle(mesh: &mut Mesh, [a, b, c]: [u32; 3], mirrored: bool, double_sided: bool) {
    let front = if mirrored { [a, c, b] } else { [a, b, c] };
    mesh.indices.extend(front);
    if double_sided {
        mesh.indices.extend([front[0], front[2], front[1]]);
    }
}

/// A linear channel encoded as sRGB.
fn encode(c: f32) -> f32 {
    let c = c.clamp(0.0, 1.0);
    if c <= 0.003_130_8 {
        c * 12.92
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_shipped_model_reads_and_sits_in_metres() {
        let models = shipped().unwrap();
        for name in ["coupe", "gt", "hatch", "kart", "rally"] {
            let model = models.car(name).unwrap_or_else(|| panic!("{name} has a model"));
            let size = model.bounds.1 - model.bounds.0;
            assert!(
                size.z > 1.5 && size.z < 5.0 && size.x > 0.7 && size.x < 2.2,
                "{name}: {size}"
            );
            assert!(
                model.parts.iter().any(|p| p.role == PartRole::Paint),
                "{name} has paint"
            );
            if name != "kart" {
                for role in [PartRole::Glass, PartRole::HeadLight, PartRole::BrakeLight] {
                    assert!(model.parts.iter().any(|p| p.role == role), "{name} has {role:?}");
                }
            }
        }
        let wheel = models.wheel().unwrap();
        let size = wheel.bounds.1 - wheel.bounds.0;
        assert!(
            (size.y - 2.0).abs() < 0.05 && (size.x - 1.0).abs() < 0.05,
            "a unit wheel: {size}"
        );
        assert!(wheel.parts.iter().any(|p| p.role == PartRole::Rubber));
    }

    #[test]
    fn shipped_models_face_outward_so_back_faces_can_be_culled() {
        // Each triangle's winding agrees with its vertices' normals (which point outward by
        // construction): a flipped triangle would vanish when the renderer culls back faces.
        let models = shipped().unwrap();
        let all = models.names().filter_map(|n| models.car(n)).chain(models.wheel());
        for model in all {
            for part in &model.parts {
                let m = &part.mesh;
                let mut flipped = 0;
                for t in m.indices.chunks_exact(3) {
                    let v = |i: u32| m.vertices[i as usize];
                    let p = |i: u32| Vec3::from(v(i).position);
                    let face = (p(t[1]) - p(t[0])).cross(p(t[2]) - p(t[0]));
                    let n: Vec3 = t.iter().map(|i| Vec3::from(v(*i).normal)).sum();
                    if face.length() > 1e-9 && face.dot(n) < 0.0 {
                        flipped += 1;
                    }
                }
                assert_eq!(
                    flipped,
                    0,
                    "{:?}: {flipped} of {} triangles face inward",
                    part.role,
                    m.indices.len() / 3
                );
            }
        }
    }

    fn glb(json: &str, bin: &[u8]) -> Vec<u8> {
        let mut text = json.as_bytes().to_vec();
        while !text.len().is_multiple_of(4) {
            text.push(b' ');
        }
        let mut bin = bin.to_vec();
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let total = 12 + 8 + text.len() + 8 + bin.len();
        let mut out = Vec::new();
        out.extend(b"glTF");
        out.extend(2u32.to_le_bytes());
        out.extend((total as u32).to_le_bytes());
        out.extend((text.len() as u32).to_le_bytes());
        out.extend(b"JSON");
        out.extend(&text);
        out.extend((bin.len() as u32).to_le_bytes());
        out.extend(b"BIN\0");
        out.extend(&bin);
        out
    }

    /// One triangle; `count` and `buffer_len` are spoofable.
    fn triangle(count: u32, buffer_len: usize, extra: &str) -> Vec<u8> {
        let points: Vec<u8> = [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
            .iter()
            .flatten()
            .flat_map(|f| f.to_le_bytes())
            .collect();
        let json = format!(
            r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0{extra}}}],
            "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}}}}]}}],
            "accessors":[{{"bufferView":0,"componentType":5126,"count":{count},"type":"VEC3","min":[0,0,0],"max":[1,1,0]}}],
            "bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":36}}],
            "buffers":[{{"byteLength":{buffer_len}}}]}}"#
        );
        glb(&json, &points)
    }

    #[test]
    fn a_minimal_model_reads_with_computed_normals() {
        let model = parse("t.glb", &triangle(3, 36, "")).unwrap();
        assert_eq!(model.triangles(), 1);
        assert_eq!(model.parts[0].role, PartRole::Paint);
        assert_eq!(model.parts[0].mesh.vertices[0].normal, [0.0, 0.0, 1.0]);
    }

    #[test]
    fn malformed_models_are_clear_errors() {
        let good = triangle(3, 36, "");
        let cases: Vec<(&str, Vec<u8>, &str)> = vec![
            ("empty", Vec::new(), "not valid glTF"),
            ("garbage", b"not a model at all".to_vec(), "not valid glTF"),
            ("cut header", good[..9].to_vec(), "header"),
            (
                "header names more than the file",
                good[..good.len() - 8].to_vec(),
                "header",
            ),
            (
                "header length under 12",
                {
                    let mut b = good.clone();
                    b[8..12].copy_from_slice(&4u32.to_le_bytes());
                    b
                },
                "header",
            ),
            (
                "version 1",
                {
                    let mut b = good.clone();
                    b[4..8].copy_from_slice(&1u32.to_le_bytes());
                    b
                },
                "version 1",
            ),
            (
                "accessor reads past its view",
                triangle(4, 36, ""),
                "reads past its buffer view",
            ),
            ("huge count", triangle(u32::MAX, 36, ""), "elements"),
            (
                "buffer declares more than it holds",
                triangle(3, 4096, ""),
                "declares 4096 bytes",
            ),
            (
                "a transform of infinities",
                triangle(3, 36, r#","scale":[1e39,1,1]"#),
                "finite",
            ),
            (
                "a model in centimetres",
                triangle(3, 36, r#","scale":[430,430,430]"#),
                "centimetres",
            ),
        ];
        for (what, bytes, expect) in cases {
            let err = parse("bad.glb", &bytes).expect_err(what).to_string();
            assert!(err.starts_with("bad.glb: ") && err.contains(expect), "{what}: {err}");
        }
        // Found by the car_model fuzz target: gltf-json indexed the accessors unchecked.
        let json = r#"{"asset":{"version":"2.0"},"meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}]}"#;
        let err = parse("bad.gltf", json.as_bytes()).unwrap_err().to_string();
        assert!(err.contains("names accessor 0, the file has 0"), "{err}");
        // A truncation at every length is an error, never a panic.
        for cut in 0..good.len() {
            assert!(parse("cut.glb", &good[..cut]).is_err(), "cut at {cut}");
        }
    }

    #[test]
    fn a_file_over_the_cap_is_refused_before_it_is_parsed() {
        let path = std::env::temp_dir().join(format!("lockrace-huge-{}.glb", std::process::id()));
        std::fs::write(&path, vec![0u8; MAX_MODEL_BYTES as usize + 1]).unwrap();
        let err = read(&path).unwrap_err();
        std::fs::remove_file(&path).ok();
        assert!(matches!(err.problem, ModelProblem::TooLarge), "{err}");
        assert!(err.to_string().contains("lockrace-huge-"), "{err}");
    }

    #[test]
    fn an_external_buffer_is_refused_with_its_name() {
        let json = r#"{"asset":{"version":"2.0"},"buffers":[{"byteLength":4,"uri":"body.bin"}]}"#;
        let err = parse("car.gltf", json.as_bytes()).unwrap_err().to_string();
        assert!(err.contains("body.bin") && err.contains(".glb"), "{err}");
    }

    #[test]
    fn an_embedded_data_uri_reads_as_its_buffer() {
        let points: Vec<u8> = [[0.0f32, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]
            .iter()
            .flatten()
            .flat_map(|f| f.to_le_bytes())
            .collect();
        let data = base64::engine::general_purpose::STANDARD.encode(&points);
        let json = format!(
            r#"{{"asset":{{"version":"2.0"}},"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
            "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"material":0}}]}}],
            "materials":[{{"name":"glass","doubleSided":true}}],
            "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}}],
            "bufferViews":[{{"buffer":0,"byteLength":36}}],
            "buffers":[{{"byteLength":36,"uri":"data:application/octet-stream;base64,{data}"}}]}}"#
        );
        let model = parse("car.gltf", json.as_bytes()).unwrap();
        assert_eq!(model.parts[0].role, PartRole::Glass);
        assert_eq!(model.triangles(), 2, "double-sided: both windings");
    }
}
