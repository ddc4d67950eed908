//! The one way every target here is made: a 2D texture of a size, format, usage and samples
//! a pixel (the scene's colour and depth, the shadow map, the render scale's, the overlay's).
//! May import: wgpu.

/// A 2D texture of a size, format, usage and samples a pixel (what every target here is).
pub(crate) fn target_texture(
    device: &wgpu::Device,
    label: &str,
    (width, height): (u32, u32),
    format: wgpu::TextureFormat,
    usage: wgpu::TextureUsages,
    samples: u32,
) -> wgpu::Texture {
    device.create_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size: wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: samples,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage,
        view_formats: &[],
    })
}
