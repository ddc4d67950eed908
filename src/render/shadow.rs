//! The sun and its shadow map: where the sun shines from, the square box around what the
//! camera looks at that the shadow map covers (snapped to whole texels so shadows do not
//! crawl as the camera moves), and the depth texture and comparison sampler the scene shader
//! reads. The casters are drawn into it by [`crate::render::gpu::ScenePipeline`].
//! May import: wgpu, glam, render::{camera, texture}.

use glam::{Mat4, Vec3, Vec4Swizzles};

use crate::render::camera::Camera;

/// The direction sunlight travels: from high in the south-west, about 50 degrees up, so cars
/// throw a shadow about their own height long.
pub fn sun_direction() -> Vec3 {
    Vec3::new(-0.55, -0.8, -0.35).normalize()
}

/// Texels along each side of the shadow map.
pub const SIZE: u32 = 2048;
/// The depth format of the shadow map.
pub const FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// How far above the box's centre the sun's camera stands (m); everything within twice this
/// along the sun's rays casts.
const SUN_DISTANCE: f32 = 400.0;

/// Half the side of the box the shadow map covers for `camera` (m): a chase camera's
/// surroundings in detail, an overview's whole view coarsely.
pub fn reach(camera: &Camera) -> f32 {
    (camera.eye.distance(camera.target) * 2.5 + 35.0).clamp(40.0, 700.0)
}

/// The sun's view-projection for `camera`: an orthographic box `2 * reach` wide centred a
/// little ahead of what the camera looks at (nothing behind the camera needs a shadow), depth
/// 0 (toward the sun) to 1.
pub fn sun_view_proj(camera: &Camera) -> Mat4 {
    let sun = sun_direction();
    let r = reach(camera);
    let ahead = Vec3::new(camera.target.x - camera.eye.x, 0.0, camera.target.z - camera.eye.z).normalize_or_zero();
    let focus = camera.target + ahead * (r * 0.4);
    let view = glam::camera::rh::view::look_at_mat4(focus - sun * SUN_DISTANCE, focus, Vec3::Y);
    // Whole texels: the box moves in steps of one, so a still shadow stays still.
    let texel = 2.0 * r / SIZE as f32;
    let centre = (view * focus.extend(1.0)).xy();
    let snap = (centre / texel).round() * texel - centre;
    let view = Mat4::from_translation(snap.extend(0.0)) * view;
    // Depth 0..1 and y up, as wgpu's clip space (DirectX's convention).
    let proj = glam::camera::rh::proj::directx::orthographic(-r, r, -r, r, 0.0, 2.0 * SUN_DISTANCE);
    proj * view
}

/// The shadow map's texture and the sampler that compares against it.
pub struct ShadowMap {
    /// The depth view, drawn into by the shadow pass and read by the scene.
    pub view: wgpu::TextureView,
    /// A filtering comparison sampler: lit where the fragment is no deeper than the map.
    pub sampler: wgpu::Sampler,
}

impl ShadowMap {
    /// A `SIZE` x `SIZE` shadow map on `device`.
    pub fn new(device: &wgpu::Device) -> ShadowMap {
        let texture = crate::render::texture::target_texture(
            device,
            "shadow map",
            (SIZE, SIZE),
            FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
            1,
        );
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("shadow"),
            address_mode_u: wgpu::AddressMode::ClampToEdge,
            address_mode_v: wgpu::AddressMode::ClampToEdge,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            compare: Some(wgpu::CompareFunction::LessEqual),
            ..wgpu::SamplerDescriptor::default()
        });
        ShadowMap {
            view: texture.create_view(&wgpu::TextureViewDescriptor::default()),
            sampler,
        }
    }

    /// The depth-only pass drawing the casters into the map.
    pub fn pass<'e>(&self, encoder: &'e mut wgpu::CommandEncoder) -> wgpu::RenderPass<'e> {
        encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("shadow"),
            color_attachments: &[],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &self.view,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_box_holds_what_the_chase_camera_sees_and_moves_in_whole_texels() {
        let camera = Camera::chase(Vec3::new(10.0, 0.5, 20.0), glam::Quat::IDENTITY, 0.0);
        let m = sun_view_proj(&camera);
        // The followed car and the road 30 m ahead of it land inside the map, in depth range.
        for p in [Vec3::new(10.0, 0.5, 20.0), Vec3::new(10.0, 0.0, 50.0)] {
            let c = m * p.extend(1.0);
            assert!(c.x.abs() < 1.0 && c.y.abs() < 1.0, "{p} -> {c}");
            assert!((0.0..1.0).contains(&c.z), "{p} depth {}", c.z);
        }
        // A higher point is nearer the sun (smaller depth).
        let (low, high) = (
            m * Vec3::new(10.0, 0.0, 30.0).extend(1.0),
            m * Vec3::new(10.0, 2.0, 30.0).extend(1.0),
        );
        assert!(high.z < low.z);
        // Moving the camera by a fraction of a texel moves no texel's world point.
        let texel_uv = 1.0 / SIZE as f32;
        let moved = Camera::chase(Vec3::new(10.001, 0.5, 20.0), glam::Quat::IDENTITY, 0.0);
        let a = m * Vec3::new(12.0, 0.0, 40.0).extend(1.0);
        let b = sun_view_proj(&moved) * Vec3::new(12.0, 0.0, 40.0).extend(1.0);
        let shift = ((a.x - b.x) * 0.5 / texel_uv).abs();
        assert!(shift < 1e-2 || (shift - 1.0).abs() < 1e-2, "shift of {shift} texels");
    }
}
