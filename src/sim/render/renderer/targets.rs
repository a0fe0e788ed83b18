//! What the renderer keeps between frames and grows on demand: the render targets and the
//! readback buffer of one image size, the fixed layers of the cameras drawn over fixed meshes
//! (a few kept, the oldest dropped), and the draw uniform and spot instance buffers.

use std::num::NonZeroU64;

use super::shader_data::{DrawUniform, SpotInstance};
use super::{
    COLOR_FORMAT, COLOR_PIXEL_BYTES, COPY_ROW_ALIGNMENT, DEPTH_FORMAT, FIXED_LAYER_CACHE_SIZE,
    FixedLayer, MSAA_SAMPLES, Renderer, Targets,
};
use crate::sim::render::{Draw, PinholeCamera};

impl Renderer {
    /// Grows the draw uniform buffer to hold `draw_count` draws and the spot instance buffer
    /// `spot_count` spots (to the next power of two), where they are smaller.
    pub(super) fn reserve_uniform_slots(&mut self, draw_count: usize, spot_count: usize) {
        if draw_count > self.draw_capacity {
            self.draw_capacity = draw_count.next_power_of_two();
            let (buffer, bind_group) = make_draw_buffer(
                &self.device,
                &self.draw_layout,
                self.draw_capacity,
                self.draw_stride,
            );
            self.draw_buffer = buffer;
            self.draw_bind_group = bind_group;
        }
        if spot_count > self.spot_capacity {
            self.spot_capacity = spot_count.next_power_of_two();
            self.spot_buffer = make_spot_buffer(&self.device, self.spot_capacity);
        }
    }

    /// Makes the render targets for frames of `width_px` x `height_px` unless those kept are
    /// of that size.
    pub(super) fn ensure_targets(&mut self, width_px: u32, height_px: u32) {
        if !matches!(&self.targets, Some(t) if t.width_px == width_px && t.height_px == height_px) {
            self.targets = Some(make_targets(
                &self.device,
                &self.spot_layout,
                &self.frame_buffer,
                width_px,
                height_px,
                self.layers_fixed_meshes(),
            ));
        }
    }

    /// The fixed layer of `camera` and its `fixed` draws: its index in the cache, and whether
    /// it was just made (and must be drawn).
    pub(super) fn fixed_layer_for(
        &mut self,
        camera: &PinholeCamera,
        fixed: &[Draw],
    ) -> (usize, bool) {
        let found = self
            .fixed_layers
            .iter()
            .position(|layer| layer.camera == *camera && layer.draws == fixed);
        match found {
            Some(at) => (at, false),
            None => {
                if self.fixed_layers.len() >= FIXED_LAYER_CACHE_SIZE {
                    self.fixed_layers.remove(0);
                }
                self.fixed_layers
                    .push(make_fixed_layer(&self.device, camera, fixed));
                (self.fixed_layers.len() - 1, true)
            }
        }
    }
}

/// A draw uniform buffer of `capacity` slots `stride` bytes apart, and its bind group (one
/// slot at a dynamic offset).
pub(super) fn make_draw_buffer(
    device: &wgpu::Device,
    layout: &wgpu::BindGroupLayout,
    capacity: usize,
    stride: u64,
) -> (wgpu::Buffer, wgpu::BindGroup) {
    let buffer = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("draw uniforms"),
        size: stride * capacity as u64,
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("draw bind group"),
        layout,
        entries: &[wgpu::BindGroupEntry {
            binding: 0,
            resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                buffer: &buffer,
                offset: 0,
                size: NonZeroU64::new(std::mem::size_of::<DrawUniform>() as u64),
            }),
        }],
    });
    (buffer, bind_group)
}

/// A spot instance buffer of `capacity` spots.
pub(super) fn make_spot_buffer(device: &wgpu::Device, capacity: usize) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("spot instances"),
        size: (std::mem::size_of::<SpotInstance>() * capacity) as u64,
        usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

/// The textures of a fixed layer for `camera`'s frame size, and what it holds.
fn make_fixed_layer(device: &wgpu::Device, camera: &PinholeCamera, fixed: &[Draw]) -> FixedLayer {
    let texture = |label, samples, format| {
        device.create_texture(&wgpu::TextureDescriptor {
            label: Some(label),
            size: wgpu::Extent3d {
                width: camera.width_px,
                height: camera.height_px,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: samples,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        })
    };
    FixedLayer {
        camera: camera.clone(),
        draws: fixed.to_vec(),
        msaa: texture("fixed layer msaa colour", MSAA_SAMPLES, COLOR_FORMAT),
        depth: texture("fixed layer msaa depth", MSAA_SAMPLES, DEPTH_FORMAT),
        centre_depth: texture("fixed layer pixel-centre depth", 1, DEPTH_FORMAT),
    }
}

/// The render targets and the readback buffer of a `width_px` x `height_px` frame
/// (`layered`: the MSAA colour, depth and pixel-centre depth can be copied into from a fixed
/// layer).
fn make_targets(
    device: &wgpu::Device,
    spot_layout: &wgpu::BindGroupLayout,
    frame_buffer: &wgpu::Buffer,
    width_px: u32,
    height_px: u32,
    layered: bool,
) -> Targets {
    let size = wgpu::Extent3d {
        width: width_px,
        height: height_px,
        depth_or_array_layers: 1,
    };
    let texture = |label, samples, format, usage| {
        device.create_texture(&wgpu::TextureDescriptor {
            label: Some(label),
            size,
            mip_level_count: 1,
            sample_count: samples,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage,
            view_formats: &[],
        })
    };
    // On GL, render attachments only: there a multisampled texture with TEXTURE_BINDING
    // breaks the resolve (llvmpipe, Mesa 22.3), a renderbuffer does not; elsewhere the fixed
    // layer is copied in.
    let copied_into = if layered {
        wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_DST
    } else {
        wgpu::TextureUsages::RENDER_ATTACHMENT
    };
    let msaa = texture("msaa colour", MSAA_SAMPLES, COLOR_FORMAT, copied_into);
    let msaa_view = msaa.create_view(&wgpu::TextureViewDescriptor::default());
    let resolved = texture(
        "resolved colour",
        1,
        COLOR_FORMAT,
        wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
    );
    let resolved_view = resolved.create_view(&wgpu::TextureViewDescriptor::default());
    let depth = texture("msaa depth", MSAA_SAMPLES, DEPTH_FORMAT, copied_into);
    let depth_view = depth.create_view(&wgpu::TextureViewDescriptor::default());
    // One sample per pixel, at its centre: the surface the spot pass lights.
    let centre_depth = texture(
        "pixel-centre depth",
        1,
        DEPTH_FORMAT,
        copied_into | wgpu::TextureUsages::TEXTURE_BINDING,
    );
    let centre_depth_view = centre_depth.create_view(&wgpu::TextureViewDescriptor::default());
    let spot_bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("spot bind group"),
        layout: spot_layout,
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: frame_buffer.as_entire_binding(),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: wgpu::BindingResource::TextureView(&centre_depth_view),
            },
        ],
    });
    let padded_bytes_per_row =
        (width_px * COLOR_PIXEL_BYTES).div_ceil(COPY_ROW_ALIGNMENT) * COPY_ROW_ALIGNMENT;
    let readback = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("readback"),
        size: u64::from(padded_bytes_per_row) * u64::from(height_px),
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    Targets {
        width_px,
        height_px,
        msaa,
        msaa_view,
        resolved,
        resolved_view,
        depth,
        depth_view,
        centre_depth,
        centre_depth_view,
        spot_bind_group,
        readback,
        padded_bytes_per_row,
    }
}
