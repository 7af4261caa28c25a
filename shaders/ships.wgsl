// Ships: a simple hull mesh drawn per ship at the pose the network delivers, lit by the sun
// and faded into the sky with distance like the sea.

// The leading fields of sea_render.wgsl's Frame (the same uniform buffer is bound).
struct Frame {
    view_proj: mat4x4<f32>,
    camera: vec4<f32>,
    sun_dir: vec4<f32>,
    grid: vec4<f32>,
    scatter_k: vec4<f32>,
    scatter_color: vec4<f32>,
    foam_color: vec4<f32>,
    misc: vec4<f32>, // x, y: grid; z: exposure
}

struct Instance {
    @location(2) m0: vec4<f32>,
    @location(3) m1: vec4<f32>,
    @location(4) m2: vec4<f32>,
    @location(5) m3: vec4<f32>,
    @location(6) color: vec4<f32>,
}

@group(0) @binding(0) var<uniform> frame: Frame;

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) color: vec3<f32>,
    @location(2) world: vec3<f32>,
}

@vertex
fn vs_ship(@location(0) pos: vec3<f32>, @location(1) normal: vec3<f32>, inst: Instance) -> VsOut {
    let m = mat4x4<f32>(inst.m0, inst.m1, inst.m2, inst.m3);
    let world = m * vec4<f32>(pos, 1.0);
    var out: VsOut;
    out.clip = frame.view_proj * world;
    out.normal = normalize((m * vec4<f32>(normal, 0.0)).xyz);
    out.color = inst.color.rgb;
    out.world = world.xyz;
    return out;
}

@fragment
fn fs_ship(in: VsOut) -> @location(0) vec4<f32> {
    let l = frame.sun_dir.xyz;
    let lit = in.color * (0.25 + 0.75 * max(dot(normalize(in.normal), l), 0.0)) * frame.sun_dir.w * 0.5;
    let dist = length(frame.camera.xyz - in.world);
    let c = mix(lit, vec3<f32>(0.6, 0.68, 0.76) * frame.sun_dir.w * 0.4, smoothstep(2000.0, 20000.0, dist));
    let e = c * frame.misc.z;
    return vec4<f32>(e / (1.0 + e), 1.0);
}
