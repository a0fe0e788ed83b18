// Scene pass of the twin's cameras (src/sim/render): Lambert-shaded meshes under one
// directional light (with a shadow map) plus ambient, a Blinn-Phong highlight of the lamp
// (metal parts; it moves with the view), plus emission (bright markers). Linear light: a
// highlight may exceed 1, the sensor saturates it.
// Output: rgb for recordings, alpha = the gray value the monochrome camera sees. vs_main also
// feeds the depth-only prepass (one sample per pixel centre) that the spot pass reads.
// Frames: positions come in the mesh frame (mm); `clip_from_mesh` is composed on the CPU in f64
// from the pinhole projection (PinholeCamera::clip_from_camera), camera_from_world and
// world_from_mesh.

struct FrameUniform {
    clip_from_camera: mat4x4<f32>,
    light_towards_in_world: vec4<f32>, // xyz: unit direction towards the light
    camera_in_world_mm: vec4<f32>,     // xyz: camera centre
    shading: vec4<f32>,                // x: ambient, y: diffuse (shadows: SHADOWS)
    spot_rgb: vec4<f32>,               // xyz: spot colour in rgb frames
    image: vec4<f32>,                  // x: width_px, y: height_px, z: focal_px
    clipping: vec4<f32>,               // x: near_mm, y: far_mm
    light_clip_from_world: mat4x4<f32>, // the lamp's orthographic view, depth 0..1
};

struct DrawUniform {
    clip_from_mesh: mat4x4<f32>,
    world_from_mesh: mat4x4<f32>,
    surface_rgb_albedo: vec4<f32>, // xyz: colour * albedo, w: albedo
    emissive: vec4<f32>,           // x: emission
    specular: vec4<f32>,           // x: specular reflectance, y: Blinn-Phong exponent
};

// Whether the lamp casts shadows (RenderSettings::shadows), set when the pipeline is built:
// with false the shadow lookup is compiled out (a CPU adapter runs both sides of a branch).
override SHADOWS: bool = true;

@group(0) @binding(0) var<uniform> frame: FrameUniform;
@group(1) @binding(0) var<uniform> draw: DrawUniform;
@group(2) @binding(0) var shadow_map: texture_depth_2d;
@group(2) @binding(1) var shadow_sampler: sampler_comparison;

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) point_in_world_mm: vec3<f32>,
    @location(1) normal_in_world: vec3<f32>,
};

@vertex
fn vs_main(
    @location(0) point_in_mesh_mm: vec3<f32>,
    @location(1) normal_in_mesh: vec3<f32>,
) -> VertexOut {
    var out: VertexOut;
    out.clip = draw.clip_from_mesh * vec4<f32>(point_in_mesh_mm, 1.0);
    out.point_in_world_mm = (draw.world_from_mesh * vec4<f32>(point_in_mesh_mm, 1.0)).xyz;
    out.normal_in_world = (draw.world_from_mesh * vec4<f32>(normal_in_mesh, 0.0)).xyz;
    return out;
}

// Shadow map pass: depth as the lamp sees it.
@vertex
fn vs_shadow(
    @location(0) point_in_mesh_mm: vec3<f32>,
    @location(1) normal_in_mesh: vec3<f32>,
) -> @builtin(position) vec4<f32> {
    let point_in_world_mm = (draw.world_from_mesh * vec4<f32>(point_in_mesh_mm, 1.0)).xyz;
    return frame.light_clip_from_world * vec4<f32>(point_in_world_mm, 1.0);
}

// Fraction of the lamp's light reaching a point (0 in shadow, 1 lit), 2 x 2 filtered taps of
// the shadow map, looked up a texel and a half off the surface along its normal.
fn lamp_visibility(point_in_world_mm: vec3<f32>, normal_in_world: vec3<f32>) -> f32 {
    let texels = f32(textureDimensions(shadow_map).x);
    let m = frame.light_clip_from_world;
    // Row 0 of the projection is the lamp's x axis over the half-width of the map.
    let mm_per_texel = 2.0 / (texels * length(vec3<f32>(m[0].x, m[1].x, m[2].x)));
    let lifted = point_in_world_mm + normal_in_world * (1.5 * mm_per_texel);
    let clip = m * vec4<f32>(lifted, 1.0);
    let uv = vec2<f32>(clip.x * 0.5 + 0.5, 0.5 - clip.y * 0.5);
    let step = 1.0 / texels;
    // Beyond the far side of the map (below every caster, e.g. a wide table) the reference
    // saturates at 1: lit unless a caster is above.
    let reference = min(clip.z, 1.0);
    var lit = 0.0;
    lit += textureSampleCompareLevel(shadow_map, shadow_sampler, uv + vec2<f32>(-0.5, -0.5) * step, reference);
    lit += textureSampleCompareLevel(shadow_map, shadow_sampler, uv + vec2<f32>(0.5, -0.5) * step, reference);
    lit += textureSampleCompareLevel(shadow_map, shadow_sampler, uv + vec2<f32>(-0.5, 0.5) * step, reference);
    lit += textureSampleCompareLevel(shadow_map, shadow_sampler, uv + vec2<f32>(0.5, 0.5) * step, reference);
    // Outside the map's footprint nothing casts (the projection is orthographic).
    let inside = all(uv >= vec2<f32>(0.0)) && all(uv <= vec2<f32>(1.0));
    return select(1.0, 0.25 * lit, inside);
}

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4<f32> {
    // Two-sided shading: the geometric face normal, turned towards the camera, decides which
    // side of a thin plate is seen; the smooth normal is flipped to that side.
    let towards_camera = frame.camera_in_world_mm.xyz - in.point_in_world_mm;
    var face = cross(dpdx(in.point_in_world_mm), dpdy(in.point_in_world_mm));
    if (dot(face, towards_camera) < 0.0) {
        face = -face;
    }
    var normal = normalize(in.normal_in_world);
    if (dot(normal, face) < 0.0) {
        normal = -normal;
    }
    let towards_light = frame.light_towards_in_world.xyz;
    var lamp = 1.0;
    if (SHADOWS) {
        lamp = lamp_visibility(in.point_in_world_mm, normal);
    }
    let lambert = max(dot(normal, towards_light), 0.0) * lamp;
    let shade = frame.shading.x + frame.shading.y * lambert;
    // Blinn-Phong: the half vector between the lamp and the eye; only on the lit side.
    let half_vector = normalize(towards_light + normalize(towards_camera));
    let facing = select(0.0, 1.0, dot(normal, towards_light) > 0.0);
    let highlight = draw.specular.x * frame.shading.y * lamp * facing
        * pow(max(dot(normal, half_vector), 1e-6), draw.specular.y);
    let emission = draw.emissive.x;
    let gray = draw.surface_rgb_albedo.w * shade + highlight + emission;
    let rgb = draw.surface_rgb_albedo.xyz * shade + vec3<f32>(highlight + emission);
    return vec4<f32>(rgb, gray);
}
