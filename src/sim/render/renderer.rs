//! The offscreen wgpu renderer: adapter choice (any adapter, CPU ones included, `WGPU_BACKEND`
//! and `WGPU_ADAPTER_NAME` respected), mesh upload, and frames: with spots, a depth prepass at
//! one sample per pixel centre; a scene pass into 4x MSAA colour and depth; with spots, a
//! laser spot pass that reads the prepass depth (see [`super::spot`]); the MSAA resolve; then
//! readback of half floats (rows padded to 256 bytes on the GPU side, unpadded here), all four
//! channels ([`Renderer::render`]) or the gray one alone ([`Renderer::render_gray`]). Meshes
//! that do not move can be drawn once per camera: [`Renderer::render_gray_over_fixed`] keeps
//! the scene pass's samples and the pixel-centre depth after them (a `FixedLayer`) and draws
//! only the moving meshes over a copy, which gives the same frame to the bit.

use std::borrow::Cow;
use std::num::NonZeroU64;
use std::sync::{Arc, Mutex};

use image::{GrayImage, RgbImage};
use nalgebra::Matrix4;
use wgpu::util::DeviceExt;

use super::lens::LensRemap;
use super::mesh::Sidedness;
use super::{Draw, LaserSpot, MeshId, PinholeCamera, RenderError, RenderMesh, RenderSettings};

/// The WGSL of the scene pass.
const SCENE_WGSL: &str = include_str!("../../../shaders/scene.wgsl");
/// The WGSL of the laser spot pass.
const SPOT_WGSL: &str = include_str!("../../../shaders/spot.wgsl");

/// Linear light, half floats: spots and highlights beyond full scale survive to the sensor
/// ([`super::sensor`]), which saturates them.
const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba16Float;
/// Bytes of one pixel of [`COLOR_FORMAT`].
const COLOR_PIXEL_BYTES: u32 = 8;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// MSAA samples per pixel (the spot shader's `MSAA_SAMPLES`).
const MSAA_SAMPLES: u32 = 4;
/// Side of the square shadow map, texels.
const SHADOW_MAP_PX: u32 = 1024;
/// wgpu's required alignment of `bytes_per_row` in texture-to-buffer copies.
const COPY_ROW_ALIGNMENT: u32 = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;

/// Per-frame uniform; the layout of `FrameUniform` in both shaders.
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct FrameUniform {
    clip_from_camera: [f32; 16],
    light_towards_in_world: [f32; 4],
    camera_in_world_mm: [f32; 4],
    shading: [f32; 4],
    spot_rgb: [f32; 4],
    image: [f32; 4],
    clipping: [f32; 4],
    light_clip_from_world: [f32; 16],
}

/// Per-draw uniform; the layout of `DrawUniform` in scene.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct DrawUniform {
    clip_from_mesh: [f32; 16],
    world_from_mesh: [f32; 16],
    surface_rgb_albedo: [f32; 4],
    emissive: [f32; 4],
    /// x: specular reflectance, y: Blinn-Phong exponent.
    specular: [f32; 4],
}

/// One vertex as the scene pass reads it.
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Vertex {
    point_in_mesh_mm: [f32; 3],
    normal_in_mesh: [f32; 3],
}

/// One spot as the spot pass reads it (instance data).
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct SpotInstance {
    centre_in_camera_mm: [f32; 3],
    sigma_mm_intensity: [f32; 2],
}

struct GpuMesh {
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    index_count: u32,
    /// Closed mesh: drawn with back faces culled.
    culled: bool,
    surface_rgb_albedo: [f32; 4],
    emissive: f32,
    specular: [f32; 2],
    /// Bounding sphere in the mesh frame: centre and radius, mm.
    bound_centre_in_mesh_mm: nalgebra::Point3<f64>,
    bound_radius_mm: f64,
}

/// Render targets and the readback buffer for one image size, kept between frames.
struct Targets {
    width_px: u32,
    height_px: u32,
    msaa: wgpu::Texture,
    msaa_view: wgpu::TextureView,
    resolved: wgpu::Texture,
    resolved_view: wgpu::TextureView,
    depth: wgpu::Texture,
    depth_view: wgpu::TextureView,
    centre_depth: wgpu::Texture,
    centre_depth_view: wgpu::TextureView,
    spot_bind_group: wgpu::BindGroup,
    readback: wgpu::Buffer,
    padded_bytes_per_row: u32,
}

/// The fixed meshes of one camera drawn once: the scene pass's MSAA colour and depth and the
/// pixel-centre depth as they stand after those meshes, copied into a frame's targets before
/// its moving meshes are drawn over them ([`Renderer::render_gray_over_fixed`]).
struct FixedLayer {
    /// The pinhole drawn and the fixed draws: the layer holds for exactly these.
    camera: PinholeCamera,
    draws: Vec<Draw>,
    msaa: wgpu::Texture,
    depth: wgpu::Texture,
    centre_depth: wgpu::Texture,
}

/// Fixed layers kept (one per camera of a cell).
const FIXED_LAYER_CACHE_SIZE: usize = 4;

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

/// One rendered frame: linear light in units of full scale (at exposure 1), tightly packed
/// RGBA rows, top row first; RGB is the colour picture (recordings), A what the monochrome
/// camera's sensor receives ([`super::Sensor::expose`] reads it out).
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    width_px: u32,
    height_px: u32,
    rgba: Vec<f32>,
}

/// Full scale of a linear value, rounded and clamped to 8 bits (what an Rgba8Unorm target
/// stores).
fn to_8_bits(value: f32) -> u8 {
    (value * 255.0).round().clamp(0.0, 255.0) as u8
}

/// The 8-bit picture of linear gray values (rows top first), each [`to_8_bits`].
fn eight_bit_gray(width_px: u32, height_px: u32, linear: impl Iterator<Item = f32>) -> GrayImage {
    let gray = linear.map(to_8_bits).collect();
    GrayImage::from_raw(width_px, height_px, gray)
        .unwrap_or_else(|| GrayImage::new(width_px, height_px))
}

/// Every IEEE half float's value as f32, by its bits ([`f16_to_f32`] tabulated once: the
/// readback converts a frame's values by lookup).
fn f16_table() -> &'static [f32] {
    static TABLE: std::sync::OnceLock<Vec<f32>> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| (0..=u16::MAX).map(f16_to_f32).collect())
}

/// An IEEE half float's bits as f32 (normals, subnormals, infinities, NaN).
fn f16_to_f32(bits: u16) -> f32 {
    let sign = if bits & 0x8000 != 0 { -1.0 } else { 1.0 };
    let exponent = i32::from((bits >> 10) & 0x1f);
    let mantissa = f32::from(bits & 0x3ff);
    match exponent {
        0 => sign * mantissa * (2.0f32).powi(-24),
        31 if mantissa == 0.0 => sign * f32::INFINITY,
        31 => f32::NAN,
        _ => sign * (1.0 + mantissa / 1024.0) * (2.0f32).powi(exponent - 15),
    }
}

impl Frame {
    /// Width in pixels.
    pub fn width_px(&self) -> u32 {
        self.width_px
    }

    /// Height in pixels.
    pub fn height_px(&self) -> u32 {
        self.height_px
    }

    /// A frame from linear RGBA values (tests, other renderers); `None` when their count is
    /// not 4 x width x height.
    pub fn from_linear_rgba(width_px: u32, height_px: u32, rgba: Vec<f32>) -> Option<Frame> {
        (rgba.len() == 4 * width_px as usize * height_px as usize).then_some(Frame {
            width_px,
            height_px,
            rgba,
        })
    }

    /// The linear RGBA values (A = gray), rows top to bottom.
    pub fn linear_rgba(&self) -> &[f32] {
        &self.rgba
    }

    /// The linear gray values the sensor receives, rows top to bottom.
    pub fn linear_gray(&self) -> impl Iterator<Item = f32> + '_ {
        self.rgba.chunks_exact(4).map(|p| p[3])
    }

    /// The 8-bit gray picture of an ideal sensor at exposure 1 (clamped at full scale, no
    /// noise: see [`super::Sensor`]).
    pub fn gray(&self) -> GrayImage {
        eight_bit_gray(self.width_px, self.height_px, self.linear_gray())
    }

    /// The colour picture, for recordings.
    pub fn rgb(&self) -> RgbImage {
        let rgb = self
            .rgba
            .chunks_exact(4)
            .flat_map(|p| [to_8_bits(p[0]), to_8_bits(p[1]), to_8_bits(p[2])])
            .collect();
        RgbImage::from_raw(self.width_px, self.height_px, rgb)
            .unwrap_or_else(|| RgbImage::new(self.width_px, self.height_px))
    }
}

/// One rendered frame's gray channel alone (the A of [`Frame`], value for value): what a
/// monochrome camera's sensor receives, linear light in units of full scale at exposure 1,
/// rows top first. [`Renderer::render_gray`] reads back and remaps only this channel.
#[derive(Debug, Clone, PartialEq)]
pub struct GrayFrame {
    width_px: u32,
    height_px: u32,
    linear: Vec<f32>,
}

impl GrayFrame {
    /// A gray frame from linear values (tests, other renderers); `None` when their count is
    /// not width x height.
    pub fn from_linear(width_px: u32, height_px: u32, linear: Vec<f32>) -> Option<GrayFrame> {
        (linear.len() == width_px as usize * height_px as usize).then_some(GrayFrame {
            width_px,
            height_px,
            linear,
        })
    }

    /// Width in pixels.
    pub fn width_px(&self) -> u32 {
        self.width_px
    }

    /// Height in pixels.
    pub fn height_px(&self) -> u32 {
        self.height_px
    }

    /// The linear values, rows top to bottom.
    pub fn linear(&self) -> &[f32] {
        &self.linear
    }

    /// The 8-bit picture of an ideal sensor at exposure 1 (as [`Frame::gray`]).
    pub fn gray(&self) -> GrayImage {
        eight_bit_gray(self.width_px, self.height_px, self.linear.iter().copied())
    }
}

impl From<&Frame> for GrayFrame {
    fn from(frame: &Frame) -> Self {
        GrayFrame {
            width_px: frame.width_px,
            height_px: frame.height_px,
            linear: frame.linear_gray().collect(),
        }
    }
}

/// How a frame is drawn and read: the draws taken from the camera's fixed layer (the first
/// ones; `None`: every draw drawn), and the channels read back.
struct Plan<'a> {
    fixed: Option<&'a [Draw]>,
    readback: Readback,
}

/// Which channels a frame's readback converts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Readback {
    /// All four (RGB for pictures, A the gray).
    Rgba,
    /// A alone (what the sensor reads).
    Gray,
}

impl Readback {
    fn channels(self) -> usize {
        match self {
            Readback::Rgba => 4,
            Readback::Gray => 1,
        }
    }
}

/// The offscreen renderer of the twin's cameras. One per process is enough: it renders any
/// number of cameras of any size; meshes are uploaded once and placed per frame.
pub struct Renderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    adapter: AdapterSummary,
    settings: RenderSettings,
    /// Two-sided (0) and back-face culled (1).
    scene_pipeline: [wgpu::RenderPipeline; 2],
    /// Two-sided (0) and back-face culled (1).
    depth_pipeline: [wgpu::RenderPipeline; 2],
    /// Two-sided (0) and back-face culled (1).
    shadow_pipeline: [wgpu::RenderPipeline; 2],
    shadow_view: wgpu::TextureView,
    shadow_bind_group: wgpu::BindGroup,
    spot_pipeline: wgpu::RenderPipeline,
    frame_buffer: wgpu::Buffer,
    frame_bind_group: wgpu::BindGroup,
    spot_layout: wgpu::BindGroupLayout,
    draw_layout: wgpu::BindGroupLayout,
    draw_buffer: wgpu::Buffer,
    draw_bind_group: wgpu::BindGroup,
    draw_capacity: usize,
    draw_stride: u64,
    spot_buffer: wgpu::Buffer,
    spot_capacity: usize,
    meshes: Vec<GpuMesh>,
    targets: Option<Targets>,
    max_texture_px: u32,
    uncaptured: Arc<Mutex<Option<String>>>,
    /// Lens remaps of the cameras drawn, newest last.
    remaps: Vec<(RemapKey, Arc<LensRemap>)>,
    /// Fixed layers of the cameras drawn over fixed meshes, newest last.
    fixed_layers: Vec<FixedLayer>,
}

/// What a [`LensRemap`] depends on.
#[derive(Debug, Clone, Copy, PartialEq)]
struct RemapKey {
    width_px: u32,
    height_px: u32,
    focal_px: f64,
    lens: super::lens::Lens,
}

/// Remaps kept (one per camera of a cell is plenty).
const REMAP_CACHE_SIZE: usize = 8;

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
        let info = adapter.get_info();
        let summary = AdapterSummary {
            name: info.name.clone(),
            backend: info.backend,
            device_type: info.device_type,
            driver: format!("{} {}", info.driver, info.driver_info)
                .trim()
                .to_string(),
        };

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

        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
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
        })?;

        // Errors outside our error scopes (there should be none) are kept, not panicked on.
        let uncaptured = Arc::new(Mutex::new(None));
        let sink = Arc::clone(&uncaptured);
        device.on_uncaptured_error(Arc::new(move |err: wgpu::Error| {
            if let Ok(mut slot) = sink.lock() {
                slot.get_or_insert_with(|| err.to_string());
            }
        }));

        let validation = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let internal = device.push_error_scope(wgpu::ErrorFilter::Internal);
        let pipelines = build_pipelines(&device, settings.shadows);
        let internal = pollster::block_on(internal.pop());
        let validation = pollster::block_on(validation.pop());
        if let Some(err) = internal.or(validation) {
            return Err(RenderError::Gpu {
                stage: "pipeline creation",
                adapter: summary.to_string(),
                message: err.to_string(),
            });
        }
        let Pipelines {
            scene_pipeline,
            depth_pipeline,
            shadow_pipeline,
            spot_pipeline,
            frame_layout,
            spot_layout,
            draw_layout,
            shadow_layout,
        } = pipelines;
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
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                    | wgpu::TextureUsages::TEXTURE_BINDING,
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
            layout: &shadow_layout,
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

        let frame_buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("frame uniform"),
            size: std::mem::size_of::<FrameUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let frame_bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("frame bind group"),
            layout: &frame_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: frame_buffer.as_entire_binding(),
            }],
        });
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

    /// The adapter this renderer runs on.
    pub fn adapter(&self) -> &AdapterSummary {
        &self.adapter
    }

    /// The settings it renders with.
    pub fn settings(&self) -> &RenderSettings {
        &self.settings
    }

    /// Uploads a mesh once; draw it any number of times, at any pose, with the id returned.
    pub fn upload_mesh(&mut self, mesh: &RenderMesh) -> Result<MeshId, RenderError> {
        mesh.validate()?;
        let index_count =
            u32::try_from(mesh.indices.len()).map_err(|_| RenderError::InvalidMesh {
                field: "indices",
                value: format!("{} indices", mesh.indices.len()),
                accepted: "at most u32::MAX indices",
            })?;
        let vertices: Vec<Vertex> = mesh
            .positions_in_mesh_mm
            .iter()
            .zip(&mesh.normals_in_mesh)
            .map(|(p, n)| Vertex {
                point_in_mesh_mm: *p,
                normal_in_mesh: *n,
            })
            .collect();
        let sidedness = mesh.sidedness();
        let (bound_centre_in_mesh_mm, bound_radius_mm) =
            bounding_sphere(&mesh.positions_in_mesh_mm);
        let indices: Cow<[u32]> = match sidedness {
            Sidedness::ClosedCw => Cow::Owned(
                mesh.indices
                    .chunks_exact(3)
                    .flat_map(|t| [t[0], t[2], t[1]])
                    .collect(),
            ),
            Sidedness::ClosedCcw | Sidedness::TwoSided => Cow::Borrowed(&mesh.indices),
        };
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let vertex_buffer = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("mesh vertices"),
                contents: bytemuck::cast_slice(&vertices),
                usage: wgpu::BufferUsages::VERTEX,
            });
        let index_buffer = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("mesh indices"),
                contents: bytemuck::cast_slice(&indices),
                usage: wgpu::BufferUsages::INDEX,
            });
        if let Some(err) = pollster::block_on(scope.pop()) {
            return Err(self.gpu_error("mesh upload", err.to_string()));
        }
        let c = mesh.color_rgb;
        let a = mesh.albedo;
        self.meshes.push(GpuMesh {
            vertices: vertex_buffer,
            indices: index_buffer,
            index_count,
            culled: sidedness != Sidedness::TwoSided,
            surface_rgb_albedo: [c[0] * a, c[1] * a, c[2] * a, a],
            emissive: mesh.emissive,
            specular: [mesh.specular, mesh.shininess],
            bound_centre_in_mesh_mm,
            bound_radius_mm,
        });
        Ok(MeshId(self.meshes.len() - 1))
    }

    /// Forgets every uploaded mesh (and the fixed layers drawn from them), keeping the device,
    /// the pipelines, the targets and the lens remaps: a renderer made once serves one twin
    /// after another (a sweep's runs), each uploading its own meshes from id 0.
    pub fn clear_meshes(&mut self) {
        self.meshes.clear();
        self.fixed_layers.clear();
    }

    /// Renders one frame of `camera`: the meshes of `draws` at their poses, then `spots` (an
    /// empty list for the laser off). Reads it back to the CPU. A camera with a lens is drawn
    /// as the ideal pinhole with a margin and remapped through its distortion and vignetting
    /// ([`LensRemap`], cached per camera size, focal length and lens).
    pub fn render(
        &mut self,
        camera: &PinholeCamera,
        draws: &[Draw],
        spots: &[LaserSpot],
    ) -> Result<Frame, RenderError> {
        let (width_px, height_px, rgba) =
            self.render_values(camera, draws, 0, spots, Readback::Rgba)?;
        Ok(Frame {
            width_px,
            height_px,
            rgba,
        })
    }

    /// [`Self::render`]'s gray channel alone, the same values: only it is read back and
    /// remapped (a quarter of the conversion and the lens's work). What the twin's sensor reads.
    pub fn render_gray(
        &mut self,
        camera: &PinholeCamera,
        draws: &[Draw],
        spots: &[LaserSpot],
    ) -> Result<GrayFrame, RenderError> {
        let (width_px, height_px, linear) =
            self.render_values(camera, draws, 0, spots, Readback::Gray)?;
        Ok(GrayFrame {
            width_px,
            height_px,
            linear,
        })
    }

    /// [`Self::render_gray`] of `fixed` and then `moving` draws, the same values, with the
    /// fixed meshes drawn once per camera: the scene pass's samples and the pixel-centre depth
    /// after them are kept (for as long as the camera and `fixed` stay the same) and copied
    /// into each frame before `moving` is drawn over them. The twin's part and table never
    /// move while the arm does. Shadows (the arm's fall on the part) and a GL adapter (whose
    /// multisampled targets stay renderbuffers; copying them is not tried) draw everything
    /// each frame.
    pub fn render_gray_over_fixed(
        &mut self,
        camera: &PinholeCamera,
        fixed: &[Draw],
        moving: &[Draw],
        spots: &[LaserSpot],
    ) -> Result<GrayFrame, RenderError> {
        let draws: Vec<Draw> = fixed.iter().chain(moving).cloned().collect();
        let layered = if self.layers_fixed_meshes() {
            fixed.len()
        } else {
            0
        };
        let (width_px, height_px, linear) =
            self.render_values(camera, &draws, layered, spots, Readback::Gray)?;
        Ok(GrayFrame {
            width_px,
            height_px,
            linear,
        })
    }

    /// Whether [`Self::render_gray_over_fixed`] keeps the fixed meshes' layer.
    fn layers_fixed_meshes(&self) -> bool {
        !self.settings.shadows && self.adapter.backend != wgpu::Backend::Gl
    }

    /// A frame's size and its `readback` channels, interleaved, through the lens; the first
    /// `layered` draws from the camera's fixed layer (0: none).
    fn render_values(
        &mut self,
        camera: &PinholeCamera,
        draws: &[Draw],
        layered: usize,
        spots: &[LaserSpot],
        readback: Readback,
    ) -> Result<(u32, u32, Vec<f32>), RenderError> {
        camera.validate()?;
        if camera.lens.is_ideal() {
            return self.render_pinhole(camera, draws, layered, spots, readback);
        }
        let remap = self.remap_for(camera)?;
        let (_, _, ideal) = self.render_pinhole(
            &remap.render_camera(camera),
            draws,
            layered,
            spots,
            readback,
        )?;
        Ok((
            camera.width_px,
            camera.height_px,
            remap.apply(&ideal, readback.channels()),
        ))
    }

    /// The remap of `camera`'s lens, from the cache or built (and cached).
    fn remap_for(&mut self, camera: &PinholeCamera) -> Result<Arc<LensRemap>, RenderError> {
        let key = RemapKey {
            width_px: camera.width_px,
            height_px: camera.height_px,
            focal_px: camera.focal_px,
            lens: camera.lens,
        };
        if let Some((_, remap)) = self.remaps.iter().find(|(k, _)| *k == key) {
            return Ok(Arc::clone(remap));
        }
        let remap = Arc::new(LensRemap::new(camera)?);
        if self.remaps.len() >= REMAP_CACHE_SIZE {
            self.remaps.remove(0);
        }
        self.remaps.push((key, Arc::clone(&remap)));
        Ok(remap)
    }

    /// [`Self::render`] of an ideal pinhole (validated by `render`, or derived from one that
    /// was).
    fn render_pinhole(
        &mut self,
        camera: &PinholeCamera,
        draws: &[Draw],
        layered: usize,
        spots: &[LaserSpot],
        readback: Readback,
    ) -> Result<(u32, u32, Vec<f32>), RenderError> {
        for (what, value) in [
            ("width_px", camera.width_px),
            ("height_px", camera.height_px),
        ] {
            if value > self.max_texture_px {
                return Err(RenderError::Unsupported {
                    what: format!("camera {what}"),
                    value: value.to_string(),
                    adapter: self.adapter.to_string(),
                    accepted: format!("1..={}", self.max_texture_px),
                });
            }
        }
        for (index, spot) in spots.iter().enumerate() {
            spot.validate(index)?;
        }
        for (draw_index, draw) in draws.iter().enumerate() {
            if draw.mesh.0 >= self.meshes.len() {
                return Err(RenderError::UnknownMesh {
                    draw_index,
                    mesh_id: draw.mesh.0,
                    mesh_count: self.meshes.len(),
                });
            }
            let pose = &draw.world_from_mesh;
            if !(pose.translation.vector.iter().all(|v| v.is_finite())
                && pose.rotation.coords.iter().all(|v| v.is_finite()))
            {
                return Err(RenderError::InvalidPose {
                    draw_index,
                    pose: format!("{pose}"),
                });
            }
        }

        let settings = &self.settings;
        let camera_from_world = camera.world_from_camera.inverse();
        let clip_from_camera = camera.clip_from_camera(settings.near_mm, settings.far_mm);
        let light = settings.light_towards_in_world.normalize();
        let eye = camera.world_from_camera.translation.vector;
        let frame_uniform = FrameUniform {
            clip_from_camera: to_f32_columns(&clip_from_camera),
            light_towards_in_world: [light.x as f32, light.y as f32, light.z as f32, 0.0],
            camera_in_world_mm: [eye.x as f32, eye.y as f32, eye.z as f32, 1.0],
            shading: [settings.ambient as f32, settings.diffuse as f32, 0.0, 0.0],
            spot_rgb: [
                settings.spot_rgb[0] as f32,
                settings.spot_rgb[1] as f32,
                settings.spot_rgb[2] as f32,
                0.0,
            ],
            image: [
                camera.width_px as f32,
                camera.height_px as f32,
                camera.focal_px as f32,
                0.0,
            ],
            clipping: [settings.near_mm as f32, settings.far_mm as f32, 0.0, 0.0],
            light_clip_from_world: to_f32_columns(&self.light_clip_from_world(&light, draws)),
        };
        let draw_uniforms: Vec<(usize, DrawUniform)> = draws
            .iter()
            .map(|draw| {
                let mesh = &self.meshes[draw.mesh.0];
                let camera_from_mesh = camera_from_world * draw.world_from_mesh;
                let uniform = DrawUniform {
                    clip_from_mesh: to_f32_columns(
                        &(clip_from_camera * camera_from_mesh.to_homogeneous()),
                    ),
                    world_from_mesh: to_f32_columns(&draw.world_from_mesh.to_homogeneous()),
                    surface_rgb_albedo: mesh.surface_rgb_albedo,
                    emissive: [mesh.emissive, 0.0, 0.0, 0.0],
                    specular: [mesh.specular[0], mesh.specular[1], 0.0, 0.0],
                };
                (draw.mesh.0, uniform)
            })
            .collect();
        // Spots on or behind the near plane cannot be seen.
        // Spots on or behind the near plane, or whose quad misses the image, cannot be seen;
        // the others' quads bound the region the depth prepass must cover.
        let mut spot_region = PixelBox::empty();
        let spot_instances: Vec<SpotInstance> = spots
            .iter()
            .filter_map(|spot| {
                let c = camera_from_world.transform_point(&spot.centre_in_world_mm);
                if !(c.z > settings.near_mm && spot.intensity > 0.0) {
                    return None;
                }
                let centre_px = camera.project_ideal_from_camera(&c)?;
                let reach_mm = SPOT_REACH_SIGMAS * spot.sigma_mm;
                let half_px = SPOT_QUAD_STRETCH * camera.focal_px * reach_mm
                    / (c.z - reach_mm).max(settings.near_mm)
                    + SPOT_QUAD_MARGIN_PX;
                let quad = PixelBox::around(&centre_px, half_px + 2.0).clipped(camera);
                if quad.is_empty() {
                    return None;
                }
                spot_region = spot_region.union(&quad);
                Some(SpotInstance {
                    centre_in_camera_mm: [c.x as f32, c.y as f32, c.z as f32],
                    sigma_mm_intensity: [spot.sigma_mm as f32, spot.intensity as f32],
                })
            })
            .collect();

        let validation = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let out_of_memory = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let internal = self.device.push_error_scope(wgpu::ErrorFilter::Internal);
        let result = self.encode_and_read(
            camera,
            &frame_uniform,
            &draw_uniforms,
            (&spot_instances, &spot_region),
            Plan {
                fixed: (layered > 0).then(|| &draws[..layered.min(draws.len())]),
                readback,
            },
        );
        let internal = pollster::block_on(internal.pop());
        let oom = pollster::block_on(out_of_memory.pop());
        let invalid = pollster::block_on(validation.pop());
        if let Some(err) = internal.or(oom).or(invalid) {
            return Err(self.gpu_error("render", err.to_string()));
        }
        if let Some(message) = self.uncaptured.lock().ok().and_then(|mut slot| slot.take()) {
            return Err(self.gpu_error("render", message));
        }
        result
    }

    fn encode_and_read(
        &mut self,
        camera: &PinholeCamera,
        frame_uniform: &FrameUniform,
        draw_uniforms: &[(usize, DrawUniform)],
        (spot_instances, spot_region): (&[SpotInstance], &PixelBox),
        Plan { fixed, readback }: Plan<'_>,
    ) -> Result<(u32, u32, Vec<f32>), RenderError> {
        if draw_uniforms.len() > self.draw_capacity {
            self.draw_capacity = draw_uniforms.len().next_power_of_two();
            let (buffer, bind_group) = make_draw_buffer(
                &self.device,
                &self.draw_layout,
                self.draw_capacity,
                self.draw_stride,
            );
            self.draw_buffer = buffer;
            self.draw_bind_group = bind_group;
        }
        if spot_instances.len() > self.spot_capacity {
            self.spot_capacity = spot_instances.len().next_power_of_two();
            self.spot_buffer = make_spot_buffer(&self.device, self.spot_capacity);
        }
        let (width_px, height_px) = (camera.width_px, camera.height_px);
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
        // The fixed layer to start from: found, or made (and drawn below).
        let layer = fixed.map(|fixed| {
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
        });
        let first_drawn = fixed.map_or(0, <[Draw]>::len);
        let Some(targets) = self.targets.as_ref() else {
            return Err(self.gpu_error("render", "render targets missing".into()));
        };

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

        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("camera frame"),
            });
        if self.settings.shadows {
            // Shadow map: depth seen from the lamp, along its direction.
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
        let drawn = first_drawn.min(draw_uniforms.len())..draw_uniforms.len();
        if let Some((at, true)) = layer {
            // The fixed layer, drawn once: the scene pass's samples and the pixel-centre
            // depth over the whole frame after the fixed meshes.
            let layer = &self.fixed_layers[at];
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
        if let Some((at, _)) = layer {
            let layer = &self.fixed_layers[at];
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
            if !spot_instances.is_empty() {
                copy(&layer.centre_depth, &targets.centre_depth);
            }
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
            // Depth prepass, one sample per pixel centre, for the spot pass to read.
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
            self.draw_meshes(
                &mut pass,
                &self.depth_pipeline,
                draw_uniforms,
                drawn.clone(),
            );
        }
        {
            // Scene pass: resolves at its end unless the spot pass follows and resolves.
            let spots_follow = !spot_instances.is_empty();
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
        if !spot_instances.is_empty() {
            // Spot pass: additive over the scene, reading its depth; resolves.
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
            pass.draw(0..6, 0..spot_instances.len() as u32);
        }
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &targets.resolved,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &targets.readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(targets.padded_bytes_per_row),
                    rows_per_image: Some(height_px),
                },
            },
            wgpu::Extent3d {
                width: width_px,
                height: height_px,
                depth_or_array_layers: 1,
            },
        );
        self.queue.submit(Some(encoder.finish()));

        let slice = targets.readback.slice(..);
        let (sender, receiver) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |result| {
            let _ = sender.send(result);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|err| self.gpu_error("readback wait", err.to_string()))?;
        match receiver.recv() {
            Ok(Ok(())) => {}
            Ok(Err(err)) => return Err(self.gpu_error("readback map", err.to_string())),
            Err(err) => return Err(self.gpu_error("readback map", err.to_string())),
        }
        let row_bytes = (width_px * COLOR_PIXEL_BYTES) as usize;
        let channels = readback.channels();
        let mut values = Vec::with_capacity(channels * width_px as usize * height_px as usize);
        {
            let mapped = slice
                .get_mapped_range()
                .map_err(|err| self.gpu_error("readback view", err.to_string()))?;
            let table = f16_table();
            let half = |b: &[u8]| table[usize::from(u16::from_le_bytes([b[0], b[1]]))];
            for row in mapped.chunks_exact(targets.padded_bytes_per_row as usize) {
                let pixels = row[..row_bytes].chunks_exact(COLOR_PIXEL_BYTES as usize);
                match readback {
                    Readback::Rgba => values.extend(row[..row_bytes].chunks_exact(2).map(half)),
                    // A: the pixel's last half float.
                    Readback::Gray => values.extend(pixels.map(|p| half(&p[6..8]))),
                }
            }
        }
        targets.readback.unmap();
        Ok((width_px, height_px, values))
    }

    /// The lamp's orthographic projection: looking along the light, covering the bounding
    /// sphere of the closed meshes drawn (the shadow casters: an open sheet such as a table
    /// top only receives), or of everything when none is closed; depth 0..1 across it.
    /// Orthographic, so a caster's shadow stays inside the map; points beyond it are lit.
    fn light_clip_from_world(
        &self,
        light_towards: &nalgebra::Vector3<f64>,
        draws: &[Draw],
    ) -> Matrix4<f64> {
        let mut lo = nalgebra::Vector3::repeat(f64::INFINITY);
        let mut hi = nalgebra::Vector3::repeat(f64::NEG_INFINITY);
        let any_closed = draws
            .iter()
            .any(|draw| self.meshes.get(draw.mesh.0).is_some_and(|mesh| mesh.culled));
        for draw in draws {
            if let Some(mesh) = self
                .meshes
                .get(draw.mesh.0)
                .filter(|mesh| mesh.culled || !any_closed)
            {
                let centre = draw.world_from_mesh * mesh.bound_centre_in_mesh_mm;
                let reach = nalgebra::Vector3::repeat(mesh.bound_radius_mm);
                lo = lo.inf(&(centre.coords - reach));
                hi = hi.sup(&(centre.coords + reach));
            }
        }
        if !(lo.iter().all(|v| v.is_finite()) && hi.iter().all(|v| v.is_finite())) {
            lo = nalgebra::Vector3::repeat(-1.0);
            hi = nalgebra::Vector3::repeat(1.0);
        }
        let centre = 0.5 * (lo + hi);
        let radius = (0.5 * (hi - lo).norm()).max(1.0);
        let forward = -light_towards;
        let helper = if forward.z.abs() < 0.9 {
            nalgebra::Vector3::z()
        } else {
            nalgebra::Vector3::x()
        };
        let x_axis = helper.cross(&forward).normalize();
        let y_axis = forward.cross(&x_axis);
        let mut m = Matrix4::zeros();
        for (row, axis, scale) in [
            (0, x_axis, 1.0 / radius),
            (1, y_axis, 1.0 / radius),
            (2, forward, 0.5 / radius),
        ] {
            m[(row, 0)] = axis.x * scale;
            m[(row, 1)] = axis.y * scale;
            m[(row, 2)] = axis.z * scale;
            m[(row, 3)] = -axis.dot(&centre) * scale;
        }
        m[(2, 3)] += 0.5;
        m[(3, 3)] = 1.0;
        m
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

    fn gpu_error(&self, stage: &'static str, message: String) -> RenderError {
        RenderError::Gpu {
            stage,
            adapter: self.adapter.to_string(),
            message,
        }
    }
}

/// The spot quad reaches this many sigmas from the centre (`REACH_SIGMAS` in spot.wgsl).
const SPOT_REACH_SIGMAS: f64 = 4.5;
/// Off-axis stretch allowance of the spot quad (the 1.25 in spot.wgsl's `half_px`).
const SPOT_QUAD_STRETCH: f64 = 1.25;
/// Margin of the spot quad in pixels (the 1.5 in spot.wgsl's `half_px`).
const SPOT_QUAD_MARGIN_PX: f64 = 1.5;

/// A box of whole pixels [x0, x1) x [y0, y1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct PixelBox {
    x0: u32,
    y0: u32,
    x1: u32,
    y1: u32,
}

impl PixelBox {
    fn empty() -> Self {
        Self {
            x0: u32::MAX,
            y0: u32::MAX,
            x1: 0,
            y1: 0,
        }
    }

    fn is_empty(&self) -> bool {
        self.x0 >= self.x1 || self.y0 >= self.y1
    }

    /// The pixels touched by the square of half-size `half_px` around `centre_px`, unclipped
    /// (coordinates below 0 saturate at 0).
    fn around(centre_px: &nalgebra::Point2<f64>, half_px: f64) -> Self {
        let to_u32 = |v: f64| v.clamp(0.0, f64::from(u32::MAX)) as u32;
        Self {
            x0: to_u32((centre_px.x - half_px).floor()),
            y0: to_u32((centre_px.y - half_px).floor()),
            x1: to_u32((centre_px.x + half_px).ceil()),
            y1: to_u32((centre_px.y + half_px).ceil()),
        }
    }

    fn clipped(&self, camera: &PinholeCamera) -> Self {
        Self {
            x0: self.x0.min(camera.width_px),
            y0: self.y0.min(camera.height_px),
            x1: self.x1.min(camera.width_px),
            y1: self.y1.min(camera.height_px),
        }
    }

    fn union(&self, other: &Self) -> Self {
        Self {
            x0: self.x0.min(other.x0),
            y0: self.y0.min(other.y0),
            x1: self.x1.max(other.x1),
            y1: self.y1.max(other.y1),
        }
    }
}

/// Centre (of the bounding box) and radius of a sphere holding all `positions`, mm.
fn bounding_sphere(positions: &[[f32; 3]]) -> (nalgebra::Point3<f64>, f64) {
    let mut lo = nalgebra::Vector3::repeat(f64::INFINITY);
    let mut hi = nalgebra::Vector3::repeat(f64::NEG_INFINITY);
    for p in positions {
        let p = nalgebra::Vector3::from(p.map(f64::from));
        lo = lo.inf(&p);
        hi = hi.sup(&p);
    }
    let centre = nalgebra::Point3::from(0.5 * (lo + hi));
    let radius = positions
        .iter()
        .map(|p| (nalgebra::Point3::from(p.map(f64::from)) - centre).norm())
        .fold(0.0, f64::max);
    (centre, radius)
}

/// Column-major f32 copy of a matrix: the memory layout of WGSL's `mat4x4<f32>`.
fn to_f32_columns(matrix: &Matrix4<f64>) -> [f32; 16] {
    let mut columns = [0.0f32; 16];
    for (dst, src) in columns.iter_mut().zip(matrix.as_slice()) {
        *dst = *src as f32;
    }
    columns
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

struct Pipelines {
    /// Two-sided (0) and back-face culled (1).
    scene_pipeline: [wgpu::RenderPipeline; 2],
    /// Two-sided (0) and back-face culled (1).
    depth_pipeline: [wgpu::RenderPipeline; 2],
    /// Two-sided (0) and back-face culled (1).
    shadow_pipeline: [wgpu::RenderPipeline; 2],
    spot_pipeline: wgpu::RenderPipeline,
    frame_layout: wgpu::BindGroupLayout,
    spot_layout: wgpu::BindGroupLayout,
    draw_layout: wgpu::BindGroupLayout,
    shadow_layout: wgpu::BindGroupLayout,
}

fn uniform_layout_entry(dynamic: bool, size: u64) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding: 0,
        visibility: wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: dynamic,
            min_binding_size: NonZeroU64::new(size),
        },
        count: None,
    }
}

fn build_pipelines(device: &wgpu::Device, shadows: bool) -> Pipelines {
    let frame_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("frame layout"),
        entries: &[uniform_layout_entry(
            false,
            std::mem::size_of::<FrameUniform>() as u64,
        )],
    });
    let spot_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("spot layout"),
        entries: &[
            uniform_layout_entry(false, std::mem::size_of::<FrameUniform>() as u64),
            wgpu::BindGroupLayoutEntry {
                binding: 1,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Texture {
                    // Depth32Float read as unfilterable float: GLSL cannot textureLoad a
                    // depth texture, and this is the same data on every backend.
                    sample_type: wgpu::TextureSampleType::Float { filterable: false },
                    view_dimension: wgpu::TextureViewDimension::D2,
                    multisampled: false,
                },
                count: None,
            },
        ],
    });
    let draw_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("draw layout"),
        entries: &[uniform_layout_entry(
            true,
            std::mem::size_of::<DrawUniform>() as u64,
        )],
    });
    let scene_shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("scene.wgsl"),
        source: wgpu::ShaderSource::Wgsl(Cow::Borrowed(SCENE_WGSL)),
    });
    let spot_shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("spot.wgsl"),
        source: wgpu::ShaderSource::Wgsl(Cow::Borrowed(SPOT_WGSL)),
    });
    let shadow_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("shadow layout"),
        entries: &[
            wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Depth,
                    view_dimension: wgpu::TextureViewDimension::D2,
                    multisampled: false,
                },
                count: None,
            },
            wgpu::BindGroupLayoutEntry {
                binding: 1,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Comparison),
                count: None,
            },
        ],
    });
    let scene_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("scene pipeline layout"),
        bind_group_layouts: &[
            Some(&frame_layout),
            Some(&draw_layout),
            Some(&shadow_layout),
        ],
        immediate_size: 0,
    });
    // Depth-only passes (shadow map, pixel-centre depth) need no shadow map.
    let depth_only_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("depth-only pipeline layout"),
        bind_group_layouts: &[Some(&frame_layout), Some(&draw_layout)],
        immediate_size: 0,
    });
    let spot_pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("spot pipeline layout"),
        bind_group_layouts: &[Some(&spot_layout)],
        immediate_size: 0,
    });
    let multisample = wgpu::MultisampleState {
        count: MSAA_SAMPLES,
        mask: !0,
        alpha_to_coverage_enabled: false,
    };
    let vertex_attributes = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3];
    // Index 0: two-sided; index 1: back faces culled (closed meshes, counter-clockwise seen
    // from outside; the projection keeps the picture unmirrored, so that is CCW in NDC too).
    let cull_modes = [None, Some(wgpu::Face::Back)];
    let scene_pipeline = cull_modes.map(|cull_mode| {
        device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("scene pipeline"),
            layout: Some(&scene_layout),
            vertex: wgpu::VertexState {
                module: &scene_shader,
                entry_point: Some("vs_main"),
                compilation_options: wgpu::PipelineCompilationOptions::default(),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<Vertex>() as u64,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &vertex_attributes,
                })],
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleList,
                front_face: wgpu::FrontFace::Ccw,
                cull_mode,
                ..wgpu::PrimitiveState::default()
            },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: wgpu::StencilState::default(),
                bias: wgpu::DepthBiasState::default(),
            }),
            multisample,
            fragment: Some(wgpu::FragmentState {
                module: &scene_shader,
                entry_point: Some("fs_main"),
                // The shadow lookup exists only with shadows: a CPU adapter runs both sides
                // of a branch, so a uniform flag would not spare its cost.
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants: &[("SHADOWS", if shadows { 1.0 } else { 0.0 })],
                    ..wgpu::PipelineCompilationOptions::default()
                },
                targets: &[Some(wgpu::ColorTargetState {
                    format: COLOR_FORMAT,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        })
    });
    // Depth only, one sample per pixel: the scene's depth at pixel centres for the spot pass.
    let depth_pipeline = cull_modes.map(|cull_mode| {
        device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("pixel-centre depth pipeline"),
            layout: Some(&depth_only_layout),
            vertex: wgpu::VertexState {
                module: &scene_shader,
                entry_point: Some("vs_main"),
                compilation_options: wgpu::PipelineCompilationOptions::default(),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<Vertex>() as u64,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &vertex_attributes,
                })],
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleList,
                front_face: wgpu::FrontFace::Ccw,
                cull_mode,
                ..wgpu::PrimitiveState::default()
            },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: wgpu::StencilState::default(),
                bias: wgpu::DepthBiasState::default(),
            }),
            multisample: wgpu::MultisampleState::default(),
            fragment: None,
            multiview_mask: None,
            cache: None,
        })
    });
    // Shadow map from the lamp, slope-biased against self-shadowing acne.
    let shadow_pipeline = cull_modes.map(|cull_mode| {
        device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("shadow map pipeline"),
            layout: Some(&depth_only_layout),
            vertex: wgpu::VertexState {
                module: &scene_shader,
                entry_point: Some("vs_shadow"),
                compilation_options: wgpu::PipelineCompilationOptions::default(),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<Vertex>() as u64,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &vertex_attributes,
                })],
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleList,
                front_face: wgpu::FrontFace::Ccw,
                cull_mode,
                ..wgpu::PrimitiveState::default()
            },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: wgpu::StencilState::default(),
                bias: wgpu::DepthBiasState {
                    constant: 4,
                    slope_scale: 2.0,
                    clamp: 0.0,
                },
            }),
            multisample: wgpu::MultisampleState::default(),
            fragment: None,
            multiview_mask: None,
            cache: None,
        })
    });
    let spot_attributes = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x2];
    let additive = wgpu::BlendComponent {
        src_factor: wgpu::BlendFactor::One,
        dst_factor: wgpu::BlendFactor::One,
        operation: wgpu::BlendOperation::Add,
    };
    let spot_pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("spot pipeline"),
        layout: Some(&spot_pipeline_layout),
        vertex: wgpu::VertexState {
            module: &spot_shader,
            entry_point: Some("vs_spot"),
            compilation_options: wgpu::PipelineCompilationOptions::default(),
            buffers: &[Some(wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<SpotInstance>() as u64,
                step_mode: wgpu::VertexStepMode::Instance,
                attributes: &spot_attributes,
            })],
        },
        primitive: wgpu::PrimitiveState {
            topology: wgpu::PrimitiveTopology::TriangleList,
            cull_mode: None,
            ..wgpu::PrimitiveState::default()
        },
        depth_stencil: None,
        multisample,
        fragment: Some(wgpu::FragmentState {
            module: &spot_shader,
            entry_point: Some("fs_spot"),
            compilation_options: wgpu::PipelineCompilationOptions::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format: COLOR_FORMAT,
                blend: Some(wgpu::BlendState {
                    color: additive,
                    alpha: additive,
                }),
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    });
    Pipelines {
        scene_pipeline,
        depth_pipeline,
        shadow_pipeline,
        spot_pipeline,
        frame_layout,
        spot_layout,
        draw_layout,
        shadow_layout,
    }
}

fn make_draw_buffer(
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

fn make_spot_buffer(device: &wgpu::Device, capacity: usize) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("spot instances"),
        size: (std::mem::size_of::<SpotInstance>() * capacity) as u64,
        usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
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

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Point2};

    #[test]
    fn pixel_boxes_cover_the_square_and_clip_to_the_image() {
        let camera = PinholeCamera::new(Isometry3::identity(), 100, 80, 50.0).unwrap();
        let square = PixelBox::around(&Point2::new(10.2, 20.7), 3.0);
        assert_eq!(
            square,
            PixelBox {
                x0: 7,
                y0: 17,
                x1: 14,
                y1: 24
            }
        );
        let edge = PixelBox::around(&Point2::new(98.0, -1.0), 4.0).clipped(&camera);
        assert_eq!(
            edge,
            PixelBox {
                x0: 94,
                y0: 0,
                x1: 100,
                y1: 3
            }
        );
        let outside = PixelBox::around(&Point2::new(150.0, 40.0), 4.0).clipped(&camera);
        assert!(outside.is_empty());
        assert!(PixelBox::empty().is_empty());
        assert_eq!(PixelBox::empty().union(&square), square);
        assert_eq!(
            square.union(&edge),
            PixelBox {
                x0: 7,
                y0: 0,
                x1: 100,
                y1: 24
            }
        );
    }

    #[test]
    fn matrices_are_handed_to_wgsl_column_by_column() {
        // WGSL mat4x4 is column-major: element (row 0, column 3) is the 13th float.
        let m = Matrix4::new_translation(&nalgebra::Vector3::new(1.0, 2.0, 3.0));
        let columns = to_f32_columns(&m);
        assert_eq!(&columns[12..15], &[1.0, 2.0, 3.0]);
        assert_eq!(columns[15], 1.0);
    }
}
