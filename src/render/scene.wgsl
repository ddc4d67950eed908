// The scene shader (render::gpu): the sun's shadow pass (vs_shadow, depth only), the scene
// (vs / fs: sun and sky light, a shadow map, procedural detail per material, distance fog) and
// the sky (vs_sky / fs_sky: a gradient with a sun glow, drawn only where nothing else was).

// The look (render::gpu::Look), fixed per pipeline so that what is off is compiled out:
// software rasterizers run every branch of a shader for every pixel.
override SHADOWS: bool = true;
override DETAIL: bool = true;
// The ghosts' pipeline: see-through pixels are discarded (the others' has no discard at all).
override GHOST: bool = false;

struct Globals {
    view_proj: mat4x4<f32>,
    sun_view_proj: mat4x4<f32>,
    inv_view_proj: mat4x4<f32>,
    // xyz: the direction sunlight travels.
    sun: vec4<f32>,
    eye: vec4<f32>,
    zenith: vec4<f32>,
    horizon: vec4<f32>,
    // x: one shadow-map texel in uv, y: fog start (m), z: fog range (m).
    params: vec4<f32>,
};
@group(0) @binding(0) var<uniform> g: Globals;
@group(0) @binding(1) var shadow_map: texture_depth_2d;
@group(0) @binding(2) var shadow_sampler: sampler_comparison;

struct VIn {
    @location(0) pos: vec3<f32>, @location(1) normal: vec3<f32>,
    @location(2) m0: vec4<f32>, @location(3) m1: vec4<f32>, @location(4) m2: vec4<f32>,
    @location(5) m3: vec4<f32>, @location(6) color: vec4<f32>, @location(7) material: u32,
};
struct VOut {
    @builtin(position) clip: vec4<f32>, @location(0) n: vec3<f32>, @location(1) color: vec3<f32>,
    @location(2) @interpolate(flat) alpha: f32, @location(3) world: vec3<f32>,
    @location(4) @interpolate(flat) material: u32,
};

@vertex fn vs(v: VIn) -> VOut {
    let m = mat4x4<f32>(v.m0, v.m1, v.m2, v.m3);
    var o: VOut;
    let world = m * vec4<f32>(v.pos, 1.0);
    o.clip = g.view_proj * world;
    o.world = world.xyz;
    o.n = (m * vec4<f32>(v.normal, 0.0)).xyz;
    o.color = v.color.rgb;
    o.alpha = v.color.a;
    o.material = v.material;
    return o;
}

@vertex fn vs_shadow(v: VIn) -> @builtin(position) vec4<f32> {
    let m = mat4x4<f32>(v.m0, v.m1, v.m2, v.m3);
    return g.sun_view_proj * (m * vec4<f32>(v.pos, 1.0));
}

// Value noise: a hash per lattice point, smoothly interpolated.
fn hash2(p: vec2<f32>) -> f32 {
    var q = fract(p * vec2<f32>(0.1031, 0.1030));
    q = q + dot(q, q.yx + 33.33);
    return fract((q.x + q.y) * q.x);
}
fn noise(p: vec2<f32>) -> f32 {
    let i = floor(p);
    let f = fract(p);
    let u = f * f * (3.0 - 2.0 * f);
    let a = hash2(i);
    let b = hash2(i + vec2<f32>(1.0, 0.0));
    let c = hash2(i + vec2<f32>(0.0, 1.0));
    let d = hash2(i + vec2<f32>(1.0, 1.0));
    return mix(mix(a, b, u.x), mix(c, d, u.x), u.y);
}

// How much sun reaches `world` (0 in shadow, 1 lit): one tap of the shadow map, which the
// comparison sampler filters over the four nearest texels.
fn sunlit(world: vec3<f32>, n: vec3<f32>) -> f32 {
    // A nudge along the normal keeps a surface from shadowing itself.
    let s = g.sun_view_proj * vec4<f32>(world + n * 0.1, 1.0);
    let uv = vec2<f32>(s.x * 0.5 + 0.5, 0.5 - s.y * 0.5);
    let inside = all(uv > vec2<f32>(0.0)) && all(uv < vec2<f32>(1.0)) && s.z < 1.0;
    let lit = textureSampleCompareLevel(shadow_map, shadow_sampler, uv, s.z);
    return select(1.0, lit, inside);
}

// Per material (scene::Material's order): x grain, y patches, z mowing stripes, w gloss. One
// formula for all, without branches (see SHADOWS above).
const MATERIALS = array<vec4<f32>, 10>(
    vec4<f32>(0.0, 0.0, 0.0, 0.0),    // plain
    vec4<f32>(0.0, 0.0, 0.0, 0.45),   // paint
    vec4<f32>(0.16, 0.35, 0.0, 0.04), // asphalt
    vec4<f32>(0.08, 0.30, 0.07, 0.0), // grass
    vec4<f32>(0.35, 0.20, 0.0, 0.0),  // gravel
    vec4<f32>(0.10, 0.20, 0.0, 0.08), // concrete
    vec4<f32>(0.0, 0.0, 0.0, 0.0),    // emissive
    vec4<f32>(0.0, 0.0, 0.0, 0.06),   // rubber
    vec4<f32>(0.08, 0.30, 0.07, 0.0), // ground
    vec4<f32>(0.0, 0.0, 0.0, 0.9),    // glass
);

fn fogged(c: vec3<f32>, world: vec3<f32>) -> vec4<f32> {
    // Toward the horizon's colour from `params.y` on, so the far ground meets the sky at a
    // horizon instead of an edge (and near things keep their true colours).
    let fog = clamp((distance(world, g.eye.xyz) - g.params.y) / g.params.z, 0.0, 1.0) * 0.85;
    return vec4<f32>(mix(c, g.horizon.rgb, fog), 1.0);
}

@fragment fn fs(i: VOut) -> @location(0) vec4<f32> {
    // See-through (a ghost, alpha 0.5; solid is 1): every other pixel, a checkerboard that
    // needs no blending or sorting. Alpha is flat, never interpolated, and compared with a
    // margin: an interpolated 1.0 comes out a hair below it and punched holes in everything.
    if (GHOST && i.alpha < 0.75 && ((u32(i.clip.x) + u32(i.clip.y)) & 1u) == 0u) {
        discard;
    }
    let n = normalize(i.n);
    let l = -g.sun.xyz;
    var sun = max(dot(n, l), 0.0);
    if (SHADOWS) {
        sun = sun * sunlit(i.world, n);
    }
    if (!DETAIL) {
        let flat_lit = i.color * (0.4 + 0.6 * sun);
        return fogged(select(flat_lit, i.color * 1.2, i.material == 6u), i.world);
    }
    let d = MATERIALS[min(i.material, 9u)];
    let to_eye = g.eye.xyz - i.world;
    let dist = length(to_eye);
    let v = to_eye / max(dist, 0.001);
    // Grain fades out with distance before it could shimmer; patches and stripes in world
    // space, so the ground and the road never show a flat fill.
    let p = i.world.xz;
    let near = clamp(1.0 - dist / 160.0, 0.0, 1.0);
    let grain = hash2(floor(p * 20.0)) - 0.5;
    let patches = noise(p * 0.12) - 0.5;
    let stripe = select(-1.0, 1.0, fract(p.x / 12.0) < 0.5);
    let base = i.color * (1.0 + d.x * near * grain + d.y * patches + d.z * stripe);
    // Sky light from above, a warmer bounce from the ground below.
    let ambient = mix(vec3<f32>(0.30, 0.29, 0.26), vec3<f32>(0.40, 0.42, 0.46), n.y * 0.5 + 0.5);
    let h = normalize(l + v);
    let highlight = d.w * pow(max(dot(n, h), 0.0), 24.0 + 96.0 * d.w) * sun;
    let lit = base * (ambient + vec3<f32>(0.66, 0.64, 0.58) * sun) + vec3<f32>(highlight);
    // Lights shine in their own colour, unlit by the sun.
    return fogged(select(lit, i.color * 1.2, i.material == 6u), i.world);
}

struct SkyOut { @builtin(position) clip: vec4<f32>, @location(0) ray: vec3<f32> };

@vertex fn vs_sky(@builtin(vertex_index) k: u32) -> SkyOut {
    // One triangle over the whole screen, at the far plane (reversed depth: 0). The ray to a
    // corner is affine in the screen, so interpolating it is exact.
    let xy = vec2<f32>(f32((k << 1u) & 2u), f32(k & 2u)) * 2.0 - 1.0;
    let far = g.inv_view_proj * vec4<f32>(xy, 0.5, 1.0);
    var o: SkyOut;
    o.clip = vec4<f32>(xy, 0.0, 1.0);
    o.ray = far.xyz / far.w - g.eye.xyz;
    return o;
}

@fragment fn fs_sky(i: SkyOut) -> @location(0) vec4<f32> {
    let dir = normalize(i.ray);
    let up = clamp(dir.y, 0.0, 1.0);
    // Deeper blue overhead, and the sun's glow.
    // x^16 by four squarings: llvmpipe's pow (a log and an exp per pixel) made the sky about
    // a sixth of the fast look's frame.
    let c = max(dot(dir, -g.sun.xyz), 0.0);
    let c2 = c * c;
    let c4 = c2 * c2;
    let c8 = c4 * c4;
    let glow = c8 * c8 * 0.25;
    return vec4<f32>(mix(g.horizon.rgb, g.zenith.rgb, sqrt(up)) + vec3<f32>(1.0, 0.9, 0.7) * glow, 1.0);
}
