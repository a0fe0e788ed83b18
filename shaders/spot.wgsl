// Laser spot pass of the twin's cameras (src/sim/render/spot.rs): one screen-aligned quad per
// spot, additive, depth-tested against the scene with a tolerance that grows away from the
// centre. Each pixel receives the mean over its square of
// intensity * exp(-r^2 / (2 sigma_px^2)), computed exactly with erf, so the intensity-weighted
// centroid is unbiased. Pixel (i, j) covers [i, i+1) x [j, j+1); the projection is the same
// matrix as the scene pass (PinholeCamera::clip_from_camera).

struct FrameUniform {
    clip_from_camera: mat4x4<f32>,
    light_towards_in_world: vec4<f32>,
    camera_in_world_mm: vec4<f32>,
    shading: vec4<f32>,
    spot_rgb: vec4<f32>,
    image: vec4<f32>,      // x: width_px, y: height_px, z: focal_px
    spot_depth: vec4<f32>, // x: near_mm, y: tolerance_mm, z: slope
};

@group(0) @binding(0) var<uniform> frame: FrameUniform;

struct SpotOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) pixel_px: vec2<f32>,
    @location(1) @interpolate(flat, either) centre_px: vec2<f32>,
    // x: sigma_px, y: intensity, z: depth of the centre (camera z, mm), w: mm per pixel there
    @location(2) @interpolate(flat, either) spot: vec4<f32>,
};

// NDC depth of a point at camera depth z_mm, from the projection matrix (clip w = z).
fn depth_at(z_mm: f32) -> f32 {
    let m = frame.clip_from_camera;
    return (m[2].z * z_mm + m[3].z) / z_mm;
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
    let size_px = frame.image.xy;
    let z_mm = centre_in_camera_mm.z;
    let clip_centre = frame.clip_from_camera * vec4<f32>(centre_in_camera_mm, 1.0);
    let ndc_centre = clip_centre.xy / clip_centre.w;
    // wgpu's viewport transform: u = (x + 1) w / 2, v = (1 - y) h / 2.
    let centre_px = vec2<f32>((ndc_centre.x + 1.0) * 0.5 * size_px.x, (1.0 - ndc_centre.y) * 0.5 * size_px.y);
    let mm_per_px = z_mm / frame.image.z;
    let sigma_px = sigma_mm_intensity.x / mm_per_px;
    let half_px = 4.5 * sigma_px + 1.5;
    let pixel_px = centre_px + corners[vertex_index % 6u] * half_px;
    let near_mm = frame.spot_depth.x;
    let z_front_mm = max(z_mm - frame.spot_depth.y, near_mm * 1.0001);

    var out: SpotOut;
    out.clip = vec4<f32>(
        2.0 * pixel_px.x / size_px.x - 1.0,
        1.0 - 2.0 * pixel_px.y / size_px.y,
        depth_at(z_front_mm),
        1.0,
    );
    out.pixel_px = pixel_px;
    out.centre_px = centre_px;
    out.spot = vec4<f32>(sigma_px, sigma_mm_intensity.y, z_mm, mm_per_px);
    return out;
}

// erf, Abramowitz and Stegun 7.1.26 (absolute error below 1.5e-7).
fn erf_approx(x: f32) -> f32 {
    let t = 1.0 / (1.0 + 0.3275911 * abs(x));
    let poly = t * (0.254829592 + t * (-0.284496736 + t * (1.421413741 + t * (-1.453152027 + t * 1.061405429))));
    let y = 1.0 - poly * exp(-x * x);
    return select(-y, y, x >= 0.0);
}

struct SpotFragment {
    @location(0) color: vec4<f32>,
    @builtin(frag_depth) depth: f32,
};

@fragment
fn fs_spot(in: SpotOut) -> SpotFragment {
    let sigma_px = in.spot.x;
    let d = in.pixel_px - in.centre_px;
    let k = 1.0 / (sqrt(2.0) * sigma_px);
    let ex = erf_approx((d.x + 0.5) * k) - erf_approx((d.x - 0.5) * k);
    let ey = erf_approx((d.y + 0.5) * k) - erf_approx((d.y - 0.5) * k);
    // Mean over the pixel of exp(-r^2 / (2 sigma^2)) = (pi / 2) sigma^2 ex ey.
    let value = in.spot.y * 1.5707963 * sigma_px * sigma_px * ex * ey;

    let r_mm = length(d) * in.spot.w;
    let near_mm = frame.spot_depth.x;
    let z_front_mm = max(in.spot.z - frame.spot_depth.y - frame.spot_depth.z * r_mm, near_mm * 1.0001);

    var out: SpotFragment;
    out.color = vec4<f32>(frame.spot_rgb.xyz * value, value);
    out.depth = depth_at(z_front_mm);
    return out;
}
