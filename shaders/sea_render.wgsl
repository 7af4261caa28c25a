// Rendering the sea (the talk's "Rendering the seas"): a camera-centred radial grid to the
// horizon, displaced by the four bands (each fading out from 30 of its own periods), lit by
// the microfacet BRDF built from slope moments (LEADR), Smith masking with Walter's
// approximation, the roughness-aware Fresnel, an analytic sun, a 3x3-sample environment
// reflection with Fresnel on the sum, the fake subsurface scatter (k1..k4) and foam.
//
// The band fields are the cascade's packed storage buffers (see sea_cascade.wgsl):
// field 0 = (h, dh/dx), 1 = (Dx, Dy), 2 = (dh/dy, Jxx), 3 = (Jyy, Jxy), N x N each.
//
// Moments without a mip chain: the talk lerps second moments toward squared first moments
// by mip level. Here each band's mip level is log2(pixel footprint / grid spacing), and the
// slope variance a band loses below the footprint is restored analytically from its
// spectrum (`slope_var`, computed on the CPU), so filtering and summing stay linear.

struct Band {
    // patch_m, n, fade_start_m, enabled
    geom: vec4<f32>,
    // slope variance: E[sx^2], E[sy^2], E[sx sy], unused
    slope_var: vec4<f32>,
}

struct Frame {
    view_proj: mat4x4<f32>,
    camera: vec4<f32>,       // xyz position, w = pixel angle (rad)
    sun_dir: vec4<f32>,      // xyz towards the sun, w = sun intensity
    grid: vec4<f32>,         // yaw, half angle of the wedge, r_min, r_max
    scatter_k: vec4<f32>,    // k1..k4
    scatter_color: vec4<f32>,
    foam_color: vec4<f32>,   // rgb, w unused
    misc: vec4<f32>,         // grid rings, grid spokes, exposure, unused
    bands: array<Band, 4>,
    ewave: vec4<f32>,        // interactive waves: world x, y of cell (0, 0), cell size, N
    ewave_misc: vec4<f32>,   // enabled, border fade width (cells), unused, unused
}

@group(0) @binding(0) var<uniform> frame: Frame;
@group(1) @binding(0) var<storage, read> band0: array<vec2<f32>>;
@group(1) @binding(1) var<storage, read> band1: array<vec2<f32>>;
@group(1) @binding(2) var<storage, read> band2: array<vec2<f32>>;
@group(1) @binding(3) var<storage, read> band3: array<vec2<f32>>;
// Foam energy per band (sea_cascade.wgsl's `foam`).
@group(1) @binding(4) var<storage, read> foam0: array<f32>;
@group(1) @binding(5) var<storage, read> foam1: array<f32>;
@group(1) @binding(6) var<storage, read> foam2: array<f32>;
@group(1) @binding(7) var<storage, read> foam3: array<f32>;

fn fetch_foam(b: u32, i: u32) -> f32 {
    switch b {
        case 0u: { return foam0[i]; }
        case 1u: { return foam1[i]; }
        case 2u: { return foam2[i]; }
        default: { return foam3[i]; }
    }
}

// Bilinear, periodic foam energy of band `b` at world (x, y).
fn sample_foam(b: u32, p: vec2<f32>) -> f32 {
    let taps = bilinear_taps(b, p);
    var e = 0.0;
    for (var j = 0u; j < 4u; j++) {
        e += taps.weight[j] * fetch_foam(b, taps.index[j]);
    }
    return e;
}

const PI: f32 = 3.141592653589793;

// Interactive waves (eWave, ewave.wgsl's `export`): (h, Dx, Dy, foam) per cell of a grid that
// follows the player; added to the wind-wave sea inside its footprint, fading to zero over
// the absorbing border.
@group(1) @binding(8) var ewave_surface: texture_2d<f32>;

// Bilinear (h, Dx, Dy, foam) of the interactive waves at world (x, y), faded at the border.
fn sample_ewave(p: vec2<f32>) -> vec4<f32> {
    let e = frame.ewave;
    if frame.ewave_misc.x < 0.5 {
        return vec4<f32>(0.0);
    }
    let n = i32(e.w);
    let u = (p - e.xy) / e.z;
    let edge = min(min(u.x, u.y), min(e.w - 1.0 - u.x, e.w - 1.0 - u.y));
    if edge <= 0.0 {
        return vec4<f32>(0.0);
    }
    let uf = floor(u);
    let t = u - uf;
    let base = vec2<i32>(uf);
    var s = vec4<f32>(0.0);
    for (var j = 0u; j < 4u; j++) {
        let c = base + vec2<i32>(i32(j & 1u), i32(j >> 1u));
        let w = select(1.0 - t.x, t.x, (j & 1u) == 1u) * select(1.0 - t.y, t.y, (j >> 1u) == 1u);
        if c.x >= 0 && c.y >= 0 && c.x < n && c.y < n {
            s += w * textureLoad(ewave_surface, c, 0);
        }
    }
    return s * smoothstep(0.0, frame.ewave_misc.y, edge);
}

// Slope (dh/dx, dh/dy) of the interactive waves at world (x, y), central differences.
fn ewave_slope(p: vec2<f32>) -> vec2<f32> {
    let d = frame.ewave.z;
    let sx = sample_ewave(p + vec2<f32>(d, 0.0)).x - sample_ewave(p - vec2<f32>(d, 0.0)).x;
    let sy = sample_ewave(p + vec2<f32>(0.0, d)).x - sample_ewave(p - vec2<f32>(0.0, d)).x;
    return vec2<f32>(sx, sy) / (2.0 * d);
}

fn fetch(b: u32, i: u32) -> vec2<f32> {
    switch b {
        case 0u: { return band0[i]; }
        case 1u: { return band1[i]; }
        case 2u: { return band2[i]; }
        default: { return band3[i]; }
    }
}

// Bilinear, periodic sample of field `f` of band `b` at world (x, y): 8 values as 4 vec2s.
struct Sample {
    f0: vec2<f32>,
    f1: vec2<f32>,
    f2: vec2<f32>,
    f3: vec2<f32>,
}

// The four texels and bilinear weights of world (x, y) on band `b`'s periodic grid.
struct Taps {
    index: vec4<u32>,
    weight: vec4<f32>,
}

fn bilinear_taps(b: u32, p: vec2<f32>) -> Taps {
    let g = frame.bands[b].geom;
    let n = i32(g.y);
    let u = p / g.x * g.y;
    let uf = floor(u);
    let t = u - uf;
    let base = vec2<i32>(uf);
    var taps: Taps;
    for (var j = 0u; j < 4u; j++) {
        let dx = i32(j & 1u);
        let dy = i32(j >> 1u);
        let ix = ((base.x + dx) % n + n) % n;
        let iy = ((base.y + dy) % n + n) % n;
        taps.index[j] = u32(iy * n + ix);
        taps.weight[j] = select(1.0 - t.x, t.x, dx == 1) * select(1.0 - t.y, t.y, dy == 1);
    }
    return taps;
}

fn sample_band(b: u32, p: vec2<f32>) -> Sample {
    let n = u32(frame.bands[b].geom.y);
    let nn = n * n;
    let taps = bilinear_taps(b, p);
    var s = Sample(vec2<f32>(0.0), vec2<f32>(0.0), vec2<f32>(0.0), vec2<f32>(0.0));
    for (var j = 0u; j < 4u; j++) {
        let w = taps.weight[j];
        let i = taps.index[j];
        s.f0 += w * fetch(b, i);
        s.f1 += w * fetch(b, nn + i);
        s.f2 += w * fetch(b, 2u * nn + i);
        s.f3 += w * fetch(b, 3u * nn + i);
    }
    return s;
}

fn catmull_rom(t: f32) -> vec4<f32> {
    let t2 = t * t;
    let t3 = t2 * t;
    return 0.5 * vec4<f32>(-t3 + 2.0 * t2 - t, 3.0 * t3 - 5.0 * t2 + 2.0, -3.0 * t3 + 4.0 * t2 + t, t3 - t2);
}

// Catmull-Rom bicubic slope (dh/dx, dh/dy) of band `b` at world (x, y): the talk's bicubic
// filtering of the most detailed band, where it is magnified.
fn bicubic_slope(b: u32, p: vec2<f32>) -> vec2<f32> {
    let g = frame.bands[b].geom;
    let n = u32(g.y);
    let nn = n * n;
    let u = p / g.x * g.y;
    let uf = floor(u);
    let wx = catmull_rom(u.x - uf.x);
    let wy = catmull_rom(u.y - uf.y);
    let base = vec2<i32>(uf) - vec2<i32>(1, 1);
    var s = vec2<f32>(0.0);
    for (var j = 0; j < 4; j++) {
        let iy = u32((base.y + j) % i32(n) + i32(n)) % n;
        for (var i = 0; i < 4; i++) {
            let ix = u32((base.x + i) % i32(n) + i32(n)) % n;
            let k = iy * n + ix;
            s += wx[i] * wy[j] * vec2<f32>(fetch(b, k).y, fetch(b, 2u * nn + k).x);
        }
    }
    return s;
}

// Each band fades out between 30 and 60 of its periods from the camera.
fn fade(b: u32, dist: f32) -> f32 {
    let g = frame.bands[b].geom;
    if g.w < 0.5 {
        return 0.0;
    }
    return 1.0 - smoothstep(g.z, 2.0 * g.z, dist);
}

// The index of the finest enabled band.
fn last_band() -> u32 {
    var last = 0u;
    for (var b = 0u; b < 4u; b++) {
        if frame.bands[b].geom.w > 0.5 {
            last = b;
        }
    }
    return last;
}

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) grid_xy: vec2<f32>,
}

@vertex
fn vs_sea(@builtin(vertex_index) vi: u32) -> VsOut {
    let rings = u32(frame.misc.x);
    let spokes = u32(frame.misc.y);
    // Two triangles per quad, quads (ring, spoke).
    let quad = vi / 6u;
    let corner = array<vec2<u32>, 6>(vec2<u32>(0u, 0u), vec2<u32>(1u, 0u), vec2<u32>(0u, 1u), vec2<u32>(0u, 1u), vec2<u32>(1u, 0u), vec2<u32>(1u, 1u))[vi % 6u];
    let ring = quad / (spokes - 1u) + corner.x;
    let spoke = quad % (spokes - 1u) + corner.y;
    let r = frame.grid.z * pow(frame.grid.w / frame.grid.z, f32(ring) / f32(rings - 1u));
    let a = frame.grid.x + frame.grid.y * (2.0 * f32(spoke) / f32(spokes - 1u) - 1.0);
    let xy = frame.camera.xy + r * vec2<f32>(cos(a), sin(a));
    var d = vec3<f32>(0.0);
    for (var b = 0u; b < 4u; b++) {
        let w = fade(b, r);
        if w > 0.0 {
            let s = sample_band(b, xy);
            d += w * vec3<f32>(s.f1.x, s.f1.y, s.f0.x);
        }
    }
    let iw = sample_ewave(xy);
    d += vec3<f32>(iw.y, iw.z, iw.x);
    let world = vec3<f32>(xy + d.xy, d.z);
    var out: VsOut;
    out.clip = frame.view_proj * vec4<f32>(world, 1.0);
    out.world = world;
    out.grid_xy = xy;
    return out;
}

// Sky radiance: a gradient from the horizon to the zenith, and the sun's glow, scaled by
// the sun's intensity.
fn sky(dir: vec3<f32>) -> vec3<f32> {
    return sky_shape(dir) * 0.4 * frame.sun_dir.w;
}

fn sky_shape(dir: vec3<f32>) -> vec3<f32> {
    let sun = frame.sun_dir.xyz;
    let up = max(dir.z, 0.0);
    let horizon = vec3<f32>(0.62, 0.72, 0.82);
    let zenith = vec3<f32>(0.12, 0.28, 0.55);
    var c = mix(horizon, zenith, pow(up, 0.5));
    let cs = max(dot(dir, sun), 0.0);
    c += vec3<f32>(1.0, 0.85, 0.6) * (0.25 * pow(cs, 8.0) + 0.6 * pow(cs, 64.0));
    // Below the horizon the sky's reflection sees the far sea: darken.
    if dir.z < 0.0 {
        c = mix(c, vec3<f32>(0.05, 0.1, 0.14), clamp(-dir.z * 4.0, 0.0, 1.0));
    }
    return c;
}

// Walter's approximation of Smith's Lambda; a = 1 / (alpha tan theta).
fn smith_lambda(a: f32) -> f32 {
    if a >= 1.6 {
        return 0.0;
    }
    return (1.0 - 1.259 * a + 0.396 * a * a) / (3.535 * a + 2.181 * a * a);
}

// Projected roughness of direction w (alpha^2 = 2 sigma^2 per axis).
fn projected_alpha(w: vec3<f32>, ax2: f32, ay2: f32) -> f32 {
    let r = length(w.xy);
    if r < 1e-6 {
        return sqrt(0.5 * (ax2 + ay2));
    }
    let c = w.x / r;
    let s = w.y / r;
    return sqrt(ax2 * c * c + ay2 * s * s);
}

fn lambda_of(w: vec3<f32>, ax2: f32, ay2: f32) -> f32 {
    let tan_t = length(w.xy) / max(w.z, 1e-4);
    let alpha = projected_alpha(w, ax2, ay2);
    return smith_lambda(1.0 / max(alpha * tan_t, 1e-4));
}

@fragment
fn fs_sea(in: VsOut) -> @location(0) vec4<f32> {
    let cam = frame.camera.xyz;
    let to_eye = cam - in.world;
    let dist = length(to_eye);
    let v = to_eye / dist;
    let footprint = dist * frame.camera.w / max(v.z, 0.05);
    // First and second slope moments, summed over bands by the talk's rule.
    var m1 = vec2<f32>(0.0);
    var m2 = vec3<f32>(0.0); // E[x^2], E[y^2], E[xy]
    var foam = 0.0;
    var height = 0.0;
    for (var b = 0u; b < 4u; b++) {
        let g = frame.bands[b].geom;
        if g.w < 0.5 {
            // A band without fields (planned as roughness, or absent with zero moments):
            // all of its slope variance is unresolved.
            m2 += frame.bands[b].slope_var.xyz;
            continue;
        }
        let w = fade(b, length(in.grid_xy - cam.xy));
        let mip = log2(max(footprint / (g.x / g.y), 1e-6));
        let unresolved = clamp(0.25 * mip, 0.0, 1.0);
        var e1 = vec2<f32>(0.0);
        var e2 = vec3<f32>(0.0);
        if w > 0.0 {
            let s = sample_band(b, in.grid_xy);
            var slope = vec2<f32>(s.f0.y, s.f2.x);
            // The finest band: lerp from bilinear to bicubic as it is magnified.
            let cubic = clamp(-mip, 0.0, 1.0);
            if b == last_band() && cubic > 0.0 {
                slope = mix(slope, bicubic_slope(b, in.grid_xy), cubic);
            }
            e1 = w * (1.0 - unresolved) * slope;
            foam += w * sample_foam(b, in.grid_xy);
            height += w * s.f0.x;
        }
        // The band's variance below the footprint, or all of it once faded out.
        let lost = max(unresolved, 1.0 - w);
        e2 = vec3<f32>(e1.x * e1.x, e1.y * e1.y, e1.x * e1.y) + lost * frame.bands[b].slope_var.xyz;
        m2 += e2 + vec3<f32>(2.0 * m1.x * e1.x, 2.0 * m1.y * e1.y, m1.x * e1.y + m1.y * e1.x);
        m1 += e1;
    }
    // The interactive waves: one more layer of slope, height and foam, fully resolved.
    if frame.ewave_misc.x > 0.5 {
        let iw = sample_ewave(in.grid_xy);
        let e1 = ewave_slope(in.grid_xy);
        m2 += vec3<f32>(e1.x * e1.x, e1.y * e1.y, e1.x * e1.y) + vec3<f32>(2.0 * m1.x * e1.x, 2.0 * m1.y * e1.y, m1.x * e1.y + m1.y * e1.x);
        m1 += e1;
        height += iw.x;
        foam += iw.w;
    }
    // Turbulent energy summed over bands (and the interactive waves), as the talk does.
    foam = clamp(foam, 0.0, 1.0);
    // Covariance (LEADR), with a capillary floor and foam's extra roughness.
    var sx2 = max(m2.x - m1.x * m1.x, 0.0) + 2e-4 + 0.02 * foam;
    var sy2 = max(m2.y - m1.y * m1.y, 0.0) + 2e-4 + 0.02 * foam;
    var cxy = m2.z - m1.x * m1.y;
    cxy = clamp(cxy, -0.99 * sqrt(sx2 * sy2), 0.99 * sqrt(sx2 * sy2));
    let det = sx2 * sy2 - cxy * cxy;
    let n = normalize(vec3<f32>(-m1.x, -m1.y, 1.0));
    let l = frame.sun_dir.xyz;
    let sun_i = frame.sun_dir.w;
    let h = normalize(l + v);
    // P22 of the half vector's slope, relative to the mean slope.
    let hs = vec2<f32>(-h.x / max(h.z, 1e-4), -h.y / max(h.z, 1e-4)) - m1;
    let q = (sy2 * hs.x * hs.x - 2.0 * cxy * hs.x * hs.y + sx2 * hs.y * hs.y) / det;
    let p22 = exp(-0.5 * q) / (2.0 * PI * sqrt(det)) / pow(max(h.z, 1e-3), 4.0);
    let ax2 = 2.0 * sx2;
    let ay2 = 2.0 * sy2;
    let lam_l = lambda_of(l, ax2, ay2);
    let lam_v = lambda_of(v, ax2, ay2);
    let eta = 1.33;
    let r0 = (eta - 1.0) * (eta - 1.0) / ((eta + 1.0) * (eta + 1.0));
    let alpha_v = projected_alpha(v, ax2, ay2);
    let fresnel = r0 + (1.0 - r0) * pow(1.0 - max(dot(v, n), 0.0), 5.0) * exp(-2.69 * alpha_v) / (1.0 + 22.7 * pow(alpha_v, 1.5));
    let sun_color = vec3<f32>(1.0, 0.95, 0.85) * sun_i;
    var spec = vec3<f32>(0.0);
    if l.z > 0.0 {
        let f_sun = r0 + (1.0 - r0) * pow(1.0 - max(dot(h, l), 0.0), 5.0);
        spec = sun_color * f_sun * p22 / (4.0 * max(v.z, 1e-3) * (1.0 + lam_l + lam_v));
    }
    // Environment: 3 x 3 samples around the mirror direction, spread by the roughness.
    let r = reflect(-v, n);
    let t1 = normalize(cross(r, vec3<f32>(0.0, 0.0, 1.0)) + vec3<f32>(1e-4, 0.0, 0.0));
    let t2 = cross(t1, r);
    var env = vec3<f32>(0.0);
    let spread = sqrt(0.5 * (sx2 + sy2));
    for (var a = -1; a <= 1; a++) {
        for (var c = -1; c <= 1; c++) {
            env += sky(normalize(r + spread * (f32(a) * t1 + f32(c) * t2)));
        }
    }
    env /= 9.0;
    // Fake subsurface scatter.
    let k = frame.scatter_k;
    let hh = max(height, 0.0);
    var scatter = (k.x * hh * pow(max(dot(l, -v), 0.0), 4.0) * pow(0.5 - 0.5 * dot(l, n), 3.0) + k.y * pow(max(dot(v, n), 0.0), 2.0))
        * frame.scatter_color.rgb * sun_color / (1.0 + lam_l);
    scatter += k.z * max(dot(l, n), 0.0) * frame.scatter_color.rgb * sun_color + k.w * foam * frame.foam_color.rgb * sun_color;
    var color = (1.0 - fresnel) * scatter + spec + fresnel * env;
    let foam_lit = frame.foam_color.rgb * (0.25 + 0.75 * max(dot(l, n), 0.0)) * sun_i;
    color = mix(color, foam_lit, foam * 0.8);
    // Aerial perspective toward the horizon.
    color = mix(color, sky(-v * vec3<f32>(1.0, 1.0, -1.0)), smoothstep(2000.0, 20000.0, dist));
    return vec4<f32>(tonemap(color), 1.0);
}

fn tonemap(c: vec3<f32>) -> vec3<f32> {
    let e = c * frame.misc.z;
    return e / (1.0 + e);
}

struct SkyOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) ndc: vec2<f32>,
}

@group(0) @binding(1) var<uniform> inv_view_proj: mat4x4<f32>;

@vertex
fn vs_sky(@builtin(vertex_index) vi: u32) -> SkyOut {
    let p = array<vec2<f32>, 3>(vec2<f32>(-1.0, -1.0), vec2<f32>(3.0, -1.0), vec2<f32>(-1.0, 3.0))[vi];
    var out: SkyOut;
    out.clip = vec4<f32>(p, 1.0, 1.0);
    out.ndc = p;
    return out;
}

@fragment
fn fs_sky(in: SkyOut) -> @location(0) vec4<f32> {
    let far = inv_view_proj * vec4<f32>(in.ndc, 1.0, 1.0);
    let dir = normalize(far.xyz / far.w - frame.camera.xyz);
    return vec4<f32>(tonemap(sky(dir)), 1.0);
}

// ---------------------------------------------------------------------------------------
// Wave-top spray: particles born only on whitecaps (foam energy high and the surface
// folding, J below the foam threshold) within the view, thrown up and downwind, falling back
// under gravity and drag. One compute pass steps them; one instanced draw shows them as
// soft discs. They are eye candy: nothing else reads them, so they need not agree between
// clients (their spawn points do, being a function of the sea).

struct Particle {
    pos: vec4<f32>, // xyz, w = life left (s); dead when <= 0
    vel: vec4<f32>, // xyz, w = radius (m)
}

struct SprayParams {
    wind: vec4<f32>,   // xy: direction the wind blows towards, z: speed (m/s), w: dt (s)
    spawn: vec4<f32>,  // x: foam energy needed, y: Jacobian below which it breaks, z: radius of view (m), w: chance a dead particle tries
    counts: vec4<u32>, // x: particles, y: frame number
    proj: vec4<f32>,   // xy: the projection's x and y scale (1 / tan of the half angles)
}

@group(2) @binding(0) var<storage, read_write> spray_rw: array<Particle>;
@group(2) @binding(1) var<uniform> spray: SprayParams;
@group(3) @binding(0) var<storage, read> spray_ro: array<Particle>;
@group(3) @binding(1) var<uniform> spray_view: SprayParams;

// PCG-style integer hash to [0, 1).
fn hash01(x: u32) -> f32 {
    var h = x * 747796405u + 2891336453u;
    h = ((h >> ((h >> 28u) + 4u)) ^ h) * 277803737u;
    h = (h >> 22u) ^ h;
    return f32(h) / 4294967296.0;
}

// The surface over world (x, y): displacement, foam energy and Jacobian, summed over bands.
struct Surface {
    d: vec3<f32>,
    foam: f32,
    jac: f32,
}

fn surface_at(xy: vec2<f32>, dist: f32) -> Surface {
    var d = vec3<f32>(0.0);
    var j = vec3<f32>(0.0); // Jxx, Jyy, Jxy
    var foam = 0.0;
    for (var b = 0u; b < 4u; b++) {
        let w = fade(b, dist);
        if w > 0.0 {
            let s = sample_band(b, xy);
            d += w * vec3<f32>(s.f1.x, s.f1.y, s.f0.x);
            j += w * vec3<f32>(s.f2.y, s.f3.x, s.f3.y);
            foam += w * sample_foam(b, xy);
        }
    }
    return Surface(d, foam, (1.0 + j.x) * (1.0 + j.y) - j.z * j.z);
}

@compute @workgroup_size(64)
fn cs_sprays(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if i >= spray.counts.x {
        return;
    }
    let dt = spray.wind.w;
    var p = spray_rw[i];
    if p.pos.w > 0.0 {
        p.vel = vec4<f32>(p.vel.xyz + (vec3<f32>(0.0, 0.0, -9.81) - 1.2 * p.vel.xyz) * dt, p.vel.w);
        p.pos = vec4<f32>(p.pos.xyz + p.vel.xyz * dt, p.pos.w - dt);
        spray_rw[i] = p;
        return;
    }
    let seed = i * 9781u + spray.counts.y * 6271u;
    if hash01(seed) > spray.spawn.w {
        return;
    }
    // A candidate point in the view wedge, denser near the camera.
    let r = 8.0 + spray.spawn.z * hash01(seed + 1u) * hash01(seed + 2u);
    let a = frame.grid.x + frame.grid.y * (2.0 * hash01(seed + 3u) - 1.0);
    let xy = frame.camera.xy + r * vec2<f32>(cos(a), sin(a));
    let s = surface_at(xy, r);
    if s.foam < spray.spawn.x || s.jac > spray.spawn.y {
        return; // not a whitecap
    }
    let gust = 0.3 * spray.wind.z * (0.5 + hash01(seed + 4u));
    let side = 2.0 * vec2<f32>(hash01(seed + 5u) - 0.5, hash01(seed + 6u) - 0.5);
    let up = 1.5 + 3.0 * hash01(seed + 7u) * clamp(s.foam, 0.0, 1.0);
    p.pos = vec4<f32>(xy + s.d.xy, s.d.z + 0.2, 0.6 + 1.2 * hash01(seed + 8u));
    p.vel = vec4<f32>(spray.wind.xy * gust + side, up, 0.4 + 1.0 * hash01(seed + 9u));
    spray_rw[i] = p;
}

struct SprayOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
    @location(1) alpha: f32,
    @location(2) dist: f32,
}

@vertex
fn vs_spray(@builtin(vertex_index) vi: u32, @builtin(instance_index) ii: u32) -> SprayOut {
    let p = spray_ro[ii];
    let corner = array<vec2<f32>, 6>(vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(-1.0, 1.0), vec2<f32>(-1.0, 1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0))[vi];
    var out: SprayOut;
    out.uv = corner;
    if p.pos.w <= 0.0 {
        out.clip = vec4<f32>(2.0, 2.0, 2.0, 1.0); // dead: outside the clip volume
        out.alpha = 0.0;
        out.dist = 0.0;
        return out;
    }
    // A disc facing the camera: offset in clip space by the radius at that depth.
    let c = frame.view_proj * vec4<f32>(p.pos.xyz, 1.0);
    out.clip = vec4<f32>(c.xy + corner * p.vel.w * spray_view.proj.xy, c.z, c.w);
    out.alpha = clamp(p.pos.w * 1.5, 0.0, 1.0);
    out.dist = length(p.pos.xyz - frame.camera.xyz);
    return out;
}

@fragment
fn fs_spray(in: SprayOut) -> @location(0) vec4<f32> {
    let r2 = dot(in.uv, in.uv);
    if r2 > 1.0 {
        discard;
    }
    let l = frame.sun_dir.xyz;
    let lit = frame.foam_color.rgb * (0.45 + 0.55 * max(l.z, 0.0)) * frame.sun_dir.w;
    let a = in.alpha * (1.0 - r2) * 0.7 * (1.0 - smoothstep(300.0, 900.0, in.dist));
    return vec4<f32>(tonemap(lit), a);
}
