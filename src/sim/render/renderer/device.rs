//! The renderer's device: the adapter chosen (`WGPU_BACKEND` and `WGPU_ADAPTER_NAME`
//! respected, GPUs before CPU adapters), its MSAA support checked, the device requested with
//! the adapter's limits, the pipelines built under error scopes, and the buffers and the
//! shadow map every frame shares.

use std::sync::{Arc, Mutex};

use super::pipelines::{Pipelines, build_pipelines};
use super::shader_data::{DrawUniform, FrameUniform};
use super::targets::{make_draw_buffer, make_spot_buffer};
use super::{COLOR_FORMAT, DEPTH_FORMAT, MSAA_SAMPLES, Renderer, SHADOW_MAP_PX};
use crate::sim::render::{RenderError, RenderSettings};

/// What adapter a renderer runs on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AdapterSummary {
    /// The adapter's name (e.g. `llvmpipe (LLVM 15.0.6, 256 bits)`).
    pub name: String,
    /// The backend (`Vulkan`, `Gl`, ...).
    pub backend: wgpu::Backend,
    /// Discrete GPU, integrated GPU, CPU, ...
    pub device_type: wgpu::DeviceType,
    /// The driver and its version, as reported.
    pub driver: String,
}

impl std::fmt::Display for AdapterSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} ({:?}, {:?}, {})",
            self.name, self.backend, self.device_type, self.driver
        )
    }
}

impl Renderer {
    /// A renderer on the best adapter of the backends in `WGPU_BACKEND` (all by default), or
    /// the first whose name contains `WGPU_ADAPTER_NAME` when that is set. GPUs are preferred
    /// over CPU adapters, Vulkan/Metal/DX12 over GL.
    pub fn new(settings: RenderSettings) -> Result<Self, RenderError> {
        let descriptor = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        Self::from_instance(descriptor, settings)
    }

    /// A renderer restricted to `backends` (ignores `WGPU_BACKEND`; e.g. to compare GL and
    /// Vulkan).
    pub fn with_backends(
        backends: wgpu::Backends,
        settings: RenderSettings,
    ) -> Result<Self, RenderError> {
        let mut descriptor = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        descriptor.backends = backends;
        Self::from_instance(descriptor, settings)
    }

    fn from_instance(
        descriptor: wgpu::InstanceDescriptor,
        settings: RenderSettings,
    ) -> Result<Self, RenderError> {
        settings.validate()?;
        let backends = descriptor.backends;
        let instance = wgpu::Instance::new(descriptor);
        let adapter = choose_adapter(&instance, backends)?;
        let summary = adapter_summary(&adapter);
        check_msaa_support(&adapter, &summary)?;

        let limits = adapter.limits();
        let (device, queue) = request_device(&adapter, &limits, &summary)?;
        let uncaptured = keep_uncaptured_errors(&device);
        let Pipelines {
            scene_pipeline,
            depth_pipeline,
            shadow_pipeline,
            spot_pipeline,
            frame_layout,
            spot_layout,
            draw_layout,
            shadow_layout,
        } = checked_pipelines(&device, settings.shadows, &summary)?;
        let (shadow_view, shadow_bind_group) = make_shadow_map(&device, &shadow_layout);
        let (frame_buffer, frame_bind_group) = make_frame_buffer(&device, &frame_layout);
        let alignment = u64::from(limits.min_uniform_buffer_offset_alignment.max(1));
        let draw_size = std::mem::size_of::<DrawUniform>() as u64;
        let draw_stride = draw_size.div_ceil(alignment) * alignment;
        let draw_capacity = 16;
        let (draw_buffer, draw_bind_group) =
            make_draw_buffer(&device, &draw_layout, draw_capacity, draw_stride);
        let spot_capacity = 64;
        let spot_buffer = make_spot_buffer(&device, spot_capacity);

        Ok(Self {
            device,
            queue,
            adapter: summary,
            settings,
            scene_pipeline,
            depth_pipeline,
            shadow_pipeline,
            shadow_view,
            shadow_bind_group,
            spot_pipeline,
            frame_buffer,
            frame_bind_group,
            spot_layout,
            draw_layout,
            draw_buffer,
            draw_bind_group,
            draw_capacity,
            draw_stride,
            spot_buffer,
            spot_capacity,
            meshes: Vec::new(),
            targets: None,
            max_texture_px: limits.max_texture_dimension_2d,
            uncaptured,
            remaps: Vec::new(),
            fixed_layers: Vec::new(),
        })
    }
}

/// What `adapter` is, as a renderer reports it.
fn adapter_summary(adapter: &wgpu::Adapter) -> AdapterSummary {
    let info = adapter.get_info();
    AdapterSummary {
        name: info.name.clone(),
        backend: info.backend,
        device_type: info.device_type,
        driver: format!("{} {}", info.driver, info.driver_info)
            .trim()
            .to_string(),
    }
}

/// Refuses an adapter whose colour or depth format lacks [`MSAA_SAMPLES`] samples.
fn check_msaa_support(
    adapter: &wgpu::Adapter,
    summary: &AdapterSummary,
) -> Result<(), RenderError> {
    for format in [COLOR_FORMAT, DEPTH_FORMAT] {
        let features = adapter.get_texture_format_features(format);
        if !features.flags.sample_count_supported(MSAA_SAMPLES) {
            return Err(RenderError::Unsupported {
                what: format!("MSAA samples for {format:?}"),
                value: MSAA_SAMPLES.to_string(),
                adapter: summary.to_string(),
                accepted: format!("{:?}", features.flags.supported_sample_counts()),
            });
        }
    }
    Ok(())
}

/// The device and its queue, with every limit of the adapter.
fn request_device(
    adapter: &wgpu::Adapter,
    limits: &wgpu::Limits,
    summary: &AdapterSummary,
) -> Result<(wgpu::Device, wgpu::Queue), RenderError> {
    pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("geoloop twin cameras"),
        required_features: wgpu::Features::empty(),
        required_limits: limits.clone(),
        experimental_features: wgpu::ExperimentalFeatures::disabled(),
        memory_hints: wgpu::MemoryHints::Performance,
        trace: wgpu::Trace::Off,
    }))
    .map_err(|err| RenderError::RequestDevice {
        adapter: summary.to_string(),
        reason: err.to_string(),
    })
}

/// Errors outside our error scopes (there should be none) are kept, not panicked on: the
/// slot the next frame reports from.
fn keep_uncaptured_errors(device: &wgpu::Device) -> Arc<Mutex<Option<String>>> {
    let uncaptured = Arc::new(Mutex::new(None));
    let sink = Arc::clone(&uncaptured);
    device.on_uncaptured_error(Arc::new(move |err: wgpu::Error| {
        if let Ok(mut slot) = sink.lock() {
            slot.get_or_insert_with(|| err.to_string());
        }
    }));
    uncaptured
}

/// The pipelines, built under validation and internal error scopes: an error is refused.
fn checked_pipelines(
    device: &wgpu::Device,
    shadows: bool,
    summary: &AdapterSummary,
) -> Result<Pipelines, RenderError> {
    let validation = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let internal = device.push_error_scope(wgpu::ErrorFilter::Internal);
    let pipelines = build_pipelines(device, shadows);
    let internal = pollster::block_on(internal.pop());
    let validation = pollster::block_on(validation.pop());
    if let Some(err) = internal.or(validation) {
        return Err(RenderError::Gpu {
            stage: "pipeline creation",
            adapter: summary.to_string(),
            message: err.to_string(),
        });
    }
    Ok(pipelines)
}

/// The shadow map's depth texture (its view) and the bind group the scene pass samples it
/// through (a comparison sampler).
fn make_shadow_map(
    device: &wgpu::Device,
    shadow_layout: &wgpu::BindGroupLayout,
) -> (wgpu::TextureView, wgpu::BindGroup) {
    let shadow_view = device
        .create_texture(&wgpu::TextureDescriptor {
            label: Some("shadow map"),
            size: wgpu::Extent3d {
                width: SHADOW_MAP_PX,
                height: SHADOW_MAP_PX,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: DEPTH_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
            view_formats: &[],
        })
        .create_view(&wgpu::TextureViewDescriptor::default());
    let shadow_sampler = device.create_sampler(&wgpu::SamplerDescriptor {
        label: Some("shadow sampler"),
        address_mode_u: wgpu::AddressMode::ClampToEdge,
        address_mode_v: wgpu::AddressMode::ClampToEdge,
        address_mode_w: wgpu::AddressMode::ClampToEdge,
        mag_filter: wgpu::FilterMode::Linear,
        min_filter: wgpu::FilterMode::Linear,
        compare: Some(wgpu::CompareFunction::LessEqual),
        ..wgpu::SamplerDescriptor::default()
    });
    let shadow_bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("shadow bind group"),
        layout: shadow_layout,
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::TextureView(&shadow_view),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: wgpu::BindingResource::Sampler(&shadow_sampler),
            },
        ],
    });
    (shadow_view, shadow_bind_group)
}

/// The frame uniform's buffer and its bind group.
fn make_frame_buffer(
    device: &wgpu::Device,
    frame_layout: &wgpu::BindGroupLayout,
) -> (wgpu::Buffer, wgpu::BindGroup) {
    let frame_buffer = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("frame uniform"),
        size: std::mem::size_of::<FrameUniform>() as u64,
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let frame_bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("frame bind group"),
        layout: frame_layout,
        entries: &[wgpu::BindGroupEntry {
            binding: 0,
            resource: frame_buffer.as_entire_binding(),
        }],
    });
    (frame_buffer, frame_bind_group)
}

/// Picks an adapter: `WGPU_ADAPTER_NAME` (substring, any case) if set, else the best type.
fn choose_adapter(
    instance: &wgpu::Instance,
    backends: wgpu::Backends,
) -> Result<wgpu::Adapter, RenderError> {
    let adapters = pollster::block_on(instance.enumerate_adapters(backends));
    let name_filter = std::env::var("WGPU_ADAPTER_NAME")
        .ok()
        .filter(|name| !name.trim().is_empty());
    let rank = |adapter: &wgpu::Adapter| {
        let info = adapter.get_info();
        let type_rank = match info.device_type {
            wgpu::DeviceType::DiscreteGpu => 0,
            wgpu::DeviceType::IntegratedGpu => 1,
            wgpu::DeviceType::VirtualGpu => 2,
            wgpu::DeviceType::Other => 3,
            wgpu::DeviceType::Cpu => 4,
        };
        let backend_rank = match info.backend {
            wgpu::Backend::Gl => 1,
            _ => 0,
        };
        (type_rank, backend_rank)
    };
    adapters
        .into_iter()
        .filter(|adapter| match &name_filter {
            Some(name) => adapter
                .get_info()
                .name
                .to_lowercase()
                .contains(&name.to_lowercase()),
            None => true,
        })
        .min_by_key(rank)
        .ok_or_else(|| RenderError::NoAdapter {
            backends_tried: if backends.is_empty() {
                "none".to_string()
            } else {
                backends
                    .iter_names()
                    .map(|(name, _)| name)
                    .collect::<Vec<_>>()
                    .join(", ")
            },
            name_filter: name_filter
                .map(|name| format!(" matching WGPU_ADAPTER_NAME={name:?}"))
                .unwrap_or_default(),
        })
}
