//! A frame's passes, encoded in order into one command buffer: the shadow map (with shadows),
//! the camera's fixed layer (drawn once, then copied in), the pixel-centre depth prepass
//! (with spots, scissored to their quads), the scene pass into 4x MSAA colour and depth, and
//! the additive laser spot pass that resolves; then the readback.

use super::readback::{Readback, copy_to_readback};
use super::shader_data::{DrawUniform, FrameUniform, PixelBox, SpotInstance};
use super::{FixedLayer, Renderer, Targets};
use crate::sim::render::{Draw, PinholeCamera, RenderError};

/// How a frame is drawn and read: the draws taken from the camera's fixed layer (the first
/// ones; `None`: every draw drawn), and the channels read back.
pub(super) struct Plan<'a> {
    pub(super) fixed: Option<&'a [Draw]>,
    pub(super) readback: Readback,
}

impl Renderer {
    /// Writes a frame's uniforms and spots, encodes its passes, submits them and reads the
    /// frame back.
    pub(super) fn encode_and_read(
        &mut self,
        camera: &PinholeCamera,
        frame_uniform: &FrameUniform,
        draw_uniforms: &[(usize, DrawUniform)],
        (spot_instances, spot_region): (&[SpotInstance], &PixelBox),
        Plan { fixed, readback }: Plan<'_>,
    ) -> Result<(u32, u32, Vec<f32>), RenderError> {
        self.reserve_uniform_slots(draw_uniforms.len(), spot_instances.len());
        let (width_px, height_px) = (camera.width_px, camera.height_px);
        self.ensure_targets(width_px, height_px);
        // The fixed layer to start from: found, or made (and drawn below).
        let layer = fixed.map(|fixed| self.fixed_layer_for(camera, fixed));
        let first_drawn = fixed.map_or(0, <[Draw]>::len);
        let Some(targets) = self.targets.as_ref() else {
            return Err(self.gpu_error("render", "render targets missing".into()));
        };

        self.write_frame_data(frame_uniform, draw_uniforms, spot_instances);

        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("camera frame"),
            });
        if self.settings.shadows {
            self.encode_shadow_map(&mut encoder, draw_uniforms);
        }
        let drawn = first_drawn.min(draw_uniforms.len())..draw_uniforms.len();
        if let Some((at, true)) = layer {
            self.encode_fixed_layer(
                &mut encoder,
                &self.fixed_layers[at],
                draw_uniforms,
                first_drawn,
            );
        }
        if let Some((at, _)) = layer {
            copy_fixed_layer(
                &mut encoder,
                &self.fixed_layers[at],
                targets,
                (width_px, height_px),
                !spot_instances.is_empty(),
            );
        }
        // Without a layer every target starts cleared; with one, from the layer's copy.
        let (colour_load, depth_load) = if layer.is_some() {
            (wgpu::LoadOp::Load, wgpu::LoadOp::Load)
        } else {
            (
                wgpu::LoadOp::Clear(self.background()),
                wgpu::LoadOp::Clear(1.0),
            )
        };
        if !spot_instances.is_empty() {
            self.encode_centre_depth(
                &mut encoder,
                targets,
                depth_load,
                spot_region,
                draw_uniforms,
                drawn.clone(),
            );
        }
        self.encode_scene(
            &mut encoder,
            targets,
            (colour_load, depth_load),
            !spot_instances.is_empty(),
            draw_uniforms,
            drawn,
        );
        if !spot_instances.is_empty() {
            self.encode_spots(&mut encoder, targets, spot_instances.len());
        }
        copy_to_readback(&mut encoder, targets, width_px, height_px);
        self.queue.submit(Some(encoder.finish()));
        self.read_back(targets, width_px, height_px, readback)
    }

    /// Writes the frame uniform, each draw's uniform at its slot, and the spot instances.
    fn write_frame_data(
        &self,
        frame_uniform: &FrameUniform,
        draw_uniforms: &[(usize, DrawUniform)],
        spot_instances: &[SpotInstance],
    ) {
        self.queue
            .write_buffer(&self.frame_buffer, 0, bytemuck::bytes_of(frame_uniform));
        let stride = self.draw_stride as usize;
        let mut draw_bytes = vec![0u8; stride * draw_uniforms.len()];
        for (slot, (_, uniform)) in draw_bytes.chunks_exact_mut(stride).zip(draw_uniforms) {
            slot[..std::mem::size_of::<DrawUniform>()].copy_from_slice(bytemuck::bytes_of(uniform));
        }
        if !draw_bytes.is_empty() {
            self.queue.write_buffer(&self.draw_buffer, 0, &draw_bytes);
        }
        if !spot_instances.is_empty() {
            self.queue
                .write_buffer(&self.spot_buffer, 0, bytemuck::cast_slice(spot_instances));
        }
    }

    /// The shadow map: depth seen from the lamp, along its direction, of every draw.
    fn encode_shadow_map(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        draw_uniforms: &[(usize, DrawUniform)],
    ) {
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("shadow map"),
            color_attachments: &[],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &self.shadow_view,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        self.draw_meshes(
            &mut pass,
            &self.shadow_pipeline,
            draw_uniforms,
            0..draw_uniforms.len(),
        );
    }

    /// The fixed layer, drawn once: the scene pass's samples and the pixel-centre depth over
    /// the whole frame after the fixed meshes (the first `first_drawn` draws).
    fn encode_fixed_layer(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        layer: &FixedLayer,
        draw_uniforms: &[(usize, DrawUniform)],
        first_drawn: usize,
    ) {
        let (msaa, depth, centre) = (
            layer
                .msaa
                .create_view(&wgpu::TextureViewDescriptor::default()),
            layer
                .depth
                .create_view(&wgpu::TextureViewDescriptor::default()),
            layer
                .centre_depth
                .create_view(&wgpu::TextureViewDescriptor::default()),
        );
        {
            let mut pass = encoder.begin_render_pass(&depth_pass(
                "fixed layer centre depth",
                &centre,
                wgpu::LoadOp::Clear(1.0),
            ));
            self.draw_meshes(
                &mut pass,
                &self.depth_pipeline,
                draw_uniforms,
                0..first_drawn,
            );
        }
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("fixed layer"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &msaa,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(self.background()),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &depth,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_bind_group(2, &self.shadow_bind_group, &[]);
        self.draw_meshes(
            &mut pass,
            &self.scene_pipeline,
            draw_uniforms,
            0..first_drawn,
        );
    }

    /// Depth prepass, one sample per pixel centre, for the spot pass to read: the `drawn`
    /// draws, only where the spot quads are (`spot_region`).
    fn encode_centre_depth(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        targets: &Targets,
        depth_load: wgpu::LoadOp<f32>,
        spot_region: &PixelBox,
        draw_uniforms: &[(usize, DrawUniform)],
        drawn: std::ops::Range<usize>,
    ) {
        let mut pass = encoder.begin_render_pass(&depth_pass(
            "pixel-centre depth",
            &targets.centre_depth_view,
            depth_load,
        ));
        // Only where the spot quads are: the rest of this depth is never read.
        pass.set_scissor_rect(
            spot_region.x0,
            spot_region.y0,
            spot_region.x1 - spot_region.x0,
            spot_region.y1 - spot_region.y0,
        );
        self.draw_meshes(&mut pass, &self.depth_pipeline, draw_uniforms, drawn);
    }

    /// Scene pass of the `drawn` draws: resolves at its end unless the spot pass follows
    /// (`spots_follow`) and resolves.
    fn encode_scene(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        targets: &Targets,
        (colour_load, depth_load): (wgpu::LoadOp<wgpu::Color>, wgpu::LoadOp<f32>),
        spots_follow: bool,
        draw_uniforms: &[(usize, DrawUniform)],
        drawn: std::ops::Range<usize>,
    ) {
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("scene"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &targets.msaa_view,
                depth_slice: None,
                resolve_target: (!spots_follow).then_some(&targets.resolved_view),
                ops: wgpu::Operations {
                    load: colour_load,
                    store: if spots_follow {
                        wgpu::StoreOp::Store
                    } else {
                        wgpu::StoreOp::Discard
                    },
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &targets.depth_view,
                depth_ops: Some(wgpu::Operations {
                    load: depth_load,
                    store: wgpu::StoreOp::Discard,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_bind_group(2, &self.shadow_bind_group, &[]);
        self.draw_meshes(&mut pass, &self.scene_pipeline, draw_uniforms, drawn);
    }

    /// Spot pass: additive over the scene, reading its depth; resolves.
    fn encode_spots(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        targets: &Targets,
        spot_count: usize,
    ) {
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("laser spots"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &targets.msaa_view,
                depth_slice: None,
                resolve_target: Some(&targets.resolved_view),
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Load,
                    store: wgpu::StoreOp::Discard,
                },
            })],
            depth_stencil_attachment: None,
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_pipeline(&self.spot_pipeline);
        pass.set_bind_group(0, &targets.spot_bind_group, &[]);
        pass.set_vertex_buffer(0, self.spot_buffer.slice(..));
        pass.draw(0..6, 0..spot_count as u32);
    }

    /// Draws the meshes of `slots` of the draw uniforms, each at its slot, with the two-sided
    /// (0) or culled (1) pipeline of `pipelines` as the mesh needs.
    fn draw_meshes(
        &self,
        pass: &mut wgpu::RenderPass<'_>,
        pipelines: &[wgpu::RenderPipeline; 2],
        draw_uniforms: &[(usize, DrawUniform)],
        slots: std::ops::Range<usize>,
    ) {
        pass.set_bind_group(0, &self.frame_bind_group, &[]);
        for (slot, (mesh_index, _)) in draw_uniforms
            .iter()
            .enumerate()
            .take(slots.end)
            .skip(slots.start)
        {
            let Some(mesh) = self.meshes.get(*mesh_index) else {
                continue;
            };
            pass.set_pipeline(&pipelines[usize::from(mesh.culled)]);
            let offset = (slot as u64 * self.draw_stride) as u32;
            pass.set_bind_group(1, &self.draw_bind_group, &[offset]);
            pass.set_vertex_buffer(0, mesh.vertices.slice(..));
            pass.set_index_buffer(mesh.indices.slice(..), wgpu::IndexFormat::Uint32);
            pass.draw_indexed(0..mesh.index_count, 0, 0..1);
        }
    }

    /// The clear colour: the background's gray in every channel.
    fn background(&self) -> wgpu::Color {
        let gray = self.settings.background_gray;
        wgpu::Color {
            r: gray,
            g: gray,
            b: gray,
            a: gray,
        }
    }
}

/// Copies the fixed layer into the frame's targets of `width_px` x `height_px`: the MSAA
/// colour and depth, and the pixel-centre depth when the spot pass reads it
/// (`with_centre_depth`).
fn copy_fixed_layer(
    encoder: &mut wgpu::CommandEncoder,
    layer: &FixedLayer,
    targets: &Targets,
    (width_px, height_px): (u32, u32),
    with_centre_depth: bool,
) {
    let whole = wgpu::Extent3d {
        width: width_px,
        height: height_px,
        depth_or_array_layers: 1,
    };
    let mut copy = |from: &wgpu::Texture, to: &wgpu::Texture| {
        encoder.copy_texture_to_texture(from.as_image_copy(), to.as_image_copy(), whole);
    };
    copy(&layer.msaa, &targets.msaa);
    copy(&layer.depth, &targets.depth);
    if with_centre_depth {
        copy(&layer.centre_depth, &targets.centre_depth);
    }
}

/// A depth-only pass into `view`, starting from `load`.
fn depth_pass<'a>(
    label: &'static str,
    view: &'a wgpu::TextureView,
    load: wgpu::LoadOp<f32>,
) -> wgpu::RenderPassDescriptor<'a> {
    wgpu::RenderPassDescriptor {
        label: Some(label),
        color_attachments: &[],
        depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
            view,
            depth_ops: Some(wgpu::Operations {
                load,
                store: wgpu::StoreOp::Store,
            }),
            stencil_ops: None,
        }),
        timestamp_writes: None,
        occlusion_query_set: None,
        multiview_mask: None,
    }
}
