// Laser spot pass of the twin's cameras (src/sim/render/spot.rs). Each spot is a 3D Gaussian
// blob of light, intensity * exp(-|p - c|^2 / (2 sigma^2)), evaluated on the visible surface:
// one screen-aligned quad per spot bounds the blob's image; the surface point p seen through
// each pixel centre is rebuilt from the depth prepass (one sample per pixel centre), and the
// pixel gets the blob's value there, added to the scene. A spot hidden behind anything is
// therefore not seen, a spot on an oblique surface is foreshortened as a real one, and
// nothing needs a depth tolerance. Pixel (i, j) covers [i, i+1) x [j, j+1); the projection
// is the matrix of the scene pass (PinholeCamera::clip_from_camera).

struct FrameUniform {
    clip_from_camera: mat4x4<f32>,
    light_towards_in_world: vec4<f32>,
    camera_in_world_mm: vec4<f32>,
    shading: vec4<f32>,
    spot_rgb: vec4<f32>,  // xyz: spot colour in rgb frames
    image: vec4<f32>,     // x: width_px, y: height_px, z: focal_px
    clipping: vec4<f32>,  // x: near_mm, y: far_mm
    light_clip_from_world: mat4x4<f32>,
};

@group(0) @binding(0) var<uniform> frame: FrameUniform;
// The prepass Depth32Float, bound as unfilterable float (GLSL cannot textureLoad depth).
@group(0) @binding(1) var scene_depth: texture_2d<f32>;
// The bounding quad reaches this many sigmas from the centre (exp(-4.5^2 / 2) = 4e-5).
const REACH_SIGMAS: f32 = 4.5;

struct SpotOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) pixel_px: vec2<f32>,
    @location(1) @interpolate(flat, either) centre_in_camera_mm: vec3<f32>,
    // x: 1 / (2 sigma^2) in 1/mm^2, y: intensity
    @location(2) @interpolate(flat, either) spot: vec2<f32>,
};

// Pixel position (u right, v down) of NDC x, y under wgpu's viewport transform, and back.
fn pixel_from_ndc(ndc: vec2<f32>) -> vec2<f32> {
    return vec2<f32>((ndc.x + 1.0) * 0.5 * frame.image.x, (1.0 - ndc.y) * 0.5 * frame.image.y);
}

fn ndc_from_pixel(pixel_px: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(2.0 * pixel_px.x / frame.image.x - 1.0, 1.0 - 2.0 * pixel_px.y / frame.image.y);
}

@vertex
fn vs_spot(
    @builtin(vertex_index) vertex_index: u32,
    @location(0) centre_in_camera_mm: vec3<f32>,
    @location(1) sigma_mm_intensity: vec2<f32>,
) -> SpotOut {
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0),
        vec2<f32>(1.0, -1.0),
        vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0),
        vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, 1.0),
    );
    let sigma_mm = sigma_mm_intensity.x;
    let clip_centre = frame.clip_from_camera * vec4<f32>(centre_in_camera_mm, 1.0);
    let centre_px = pixel_from_ndc(clip_centre.xy / clip_centre.w);
    // Image radius of the ball of REACH_SIGMAS sigma around the centre, with margin for
    // off-axis stretching and for pixels partly inside.
    let reach_mm = REACH_SIGMAS * sigma_mm;
    let nearest_mm = max(centre_in_camera_mm.z - reach_mm, frame.clipping.x);
    let half_px = 1.25 * frame.image.z * reach_mm / nearest_mm + 1.5;
    let pixel_px = centre_px + corners[vertex_index % 6u] * half_px;

    var out: SpotOut;
    out.clip = vec4<f32>(ndc_from_pixel(pixel_px), 0.0, 1.0);
    out.pixel_px = pixel_px;
    out.centre_in_camera_mm = centre_in_camera_mm;
    out.spot = vec2<f32>(0.5 / (sigma_mm * sigma_mm), sigma_mm_intensity.y);
    return out;
}

// The point in the camera frame seen at `pixel_px` with NDC depth `depth`: the inverse of
// clip_from_camera (clip w = z).
fn point_in_camera_mm(pixel_px: vec2<f32>, depth: f32) -> vec3<f32> {
    let m = frame.clip_from_camera;
    let z = m[3].z / (depth - m[2].z);
    let ndc = ndc_from_pixel(pixel_px);
    return vec3<f32>((ndc.x - m[2].x) * z / m[0].x, (ndc.y - m[2].y) * z / m[1].y, z);
}

@fragment
fn fs_spot(in: SpotOut) -> @location(0) vec4<f32> {
    let texel = vec2<i32>(floor(in.pixel_px));
    let depth = textureLoad(scene_depth, texel, 0).x;
    let offset = point_in_camera_mm(in.pixel_px, depth) - in.centre_in_camera_mm;
    let value = in.spot.y * exp(-dot(offset, offset) * in.spot.x);
    return vec4<f32>(frame.spot_rgb.xyz * value, value);
}
