// The sky (needs common/frame.wgsl): Preetham et al.'s analytic daylight (Perez luminance
// distribution, zenith luminance and chromaticity from turbidity) with a sun disk, for the
// background, the environment the sea and ships reflect, and the aerial perspective.

// Perez et al.'s distribution F(theta, gamma) = (1 + A e^{B / cos theta}) (1 + C e^{D gamma}
// + E cos^2 gamma), for Y, x and y at once.
fn perez(cos_theta: f32, gamma: f32, cos_gamma: f32) -> vec3<f32> {
    let p = frame.sky.perez;
    let a = p[0].xyz;
    let b = p[1].xyz;
    let c = p[2].xyz;
    let d = p[3].xyz;
    let e = p[4].xyz;
    return (1.0 + a * exp(b / max(cos_theta, 0.01))) * (1.0 + c * exp(d * gamma) + e * cos_gamma * cos_gamma);
}

// CIE xyY to linear sRGB (Rec. 709 primaries, D65).
fn xyy_to_rgb(x: f32, y: f32, lum: f32) -> vec3<f32> {
    let big_x = x / max(y, 1e-4) * lum;
    let big_z = (1.0 - x - y) / max(y, 1e-4) * lum;
    let r = 3.2406 * big_x - 1.5372 * lum - 0.4986 * big_z;
    let g = -0.9689 * big_x + 1.8758 * lum + 0.0415 * big_z;
    let b = 0.0557 * big_x - 0.2040 * lum + 1.0570 * big_z;
    return max(vec3<f32>(r, g, b), vec3<f32>(0.0));
}

// Sky radiance in direction `dir` (unit, z up), without the sun disk: the clear sky blended
// by the cloud cover toward the CIE overcast sky, grey, Lz (1 + 2 cos theta) / 3. Below the
// horizon the sky's model is held at the horizon (the sea itself covers those directions).
fn sky_radiance(dir: vec3<f32>) -> vec3<f32> {
    let sun = frame.sun_dir.xyz;
    let cos_theta = max(dir.z, 0.0);
    let cos_gamma = clamp(dot(dir, sun), -1.0, 1.0);
    let gamma = acos(cos_gamma);
    let f = perez(cos_theta, gamma, cos_gamma);
    let z = frame.sky.zenith;
    let lum = z.x * f.x / z.w;
    let x = z.y * f.y / frame.sky.norm.x;
    let y = z.z * f.z / frame.sky.norm.y;
    let overcast = vec3<f32>(frame.sky.extinction.w * (1.0 + 2.0 * cos_theta) / 3.0);
    return mix(xyy_to_rgb(x, y, lum), overcast, frame.sky.norm.w) * frame.sky.norm.z;
}

// The sun disk's radiance in direction `dir` (zero off the disk), limb-darkened.
fn sun_disk(dir: vec3<f32>) -> vec3<f32> {
    let c = dot(dir, frame.sun_dir.xyz);
    let edge = frame.sky.sun.w;
    if c < edge || dir.z < -0.01 {
        return vec3<f32>(0.0);
    }
    let r = clamp((1.0 - c) / (1.0 - edge), 0.0, 1.0);
    let limb = 1.0 - 0.6 * (1.0 - sqrt(1.0 - r));
    // Irradiance over the disk's solid angle 2 pi (1 - cos r).
    return frame.sky.sun.xyz * limb / (2.0 * PI * (1.0 - edge));
}

// What a mirror sees in direction `dir`: the sky, the sun disk excluded (the sea's BRDF
// carries the sun), darkened below the horizon where it would see the far sea.
fn environment(dir: vec3<f32>) -> vec3<f32> {
    var c = sky_radiance(dir);
    if dir.z < 0.0 {
        c = mix(c, c * vec3<f32>(0.12, 0.18, 0.22), clamp(-dir.z * 6.0, 0.0, 1.0));
    }
    return c;
}

// Irradiance from the sky on a surface of normal n (a few directions of the upper hemisphere,
// cosine-weighted), for diffuse lighting of ships and foam.
fn sky_irradiance(n: vec3<f32>) -> vec3<f32> {
    let up = sky_radiance(vec3<f32>(0.0, 0.0, 1.0));
    let side = 0.25 * (sky_radiance(normalize(vec3<f32>(1.0, 0.0, 0.3))) + sky_radiance(normalize(vec3<f32>(-1.0, 0.0, 0.3)))
        + sky_radiance(normalize(vec3<f32>(0.0, 1.0, 0.3))) + sky_radiance(normalize(vec3<f32>(0.0, -1.0, 0.3))));
    let toward_sun = sky_radiance(normalize(vec3<f32>(frame.sun_dir.xy, 0.3)));
    let w = 0.5 + 0.5 * n.z;
    let hemi = mix(side * 0.5, mix(side, up, 0.5), w);
    let sun_side = max(dot(normalize(vec3<f32>(frame.sun_dir.xy, 0.0) + vec3<f32>(0.0, 0.0, 1e-4)), n), 0.0);
    return PI * (hemi + 0.3 * sun_side * toward_sun);
}

// Aerial perspective: `color` seen through `dist` metres of air along `dir`: attenuated by
// the air's extinction and filled with the sky's radiance toward the horizon in that
// direction (the in-scattered light of a homogeneous layer).
fn aerial(color: vec3<f32>, dir: vec3<f32>, dist: f32) -> vec3<f32> {
    let t = exp(-frame.sky.extinction.xyz * dist);
    let horizon = sky_radiance(normalize(vec3<f32>(dir.xy, max(dir.z, 0.0) * 0.3 + 0.02)));
    return color * t + horizon * (1.0 - t);
}

fn tonemap(c: vec3<f32>) -> vec3<f32> {
    let e = c * frame.misc.z;
    // ACES fitted (Narkowicz 2015).
    let a = e * (2.51 * e + 0.03);
    let b = e * (2.43 * e + 0.59) + 0.14;
    return clamp(a / b, vec3<f32>(0.0), vec3<f32>(1.0));
}
