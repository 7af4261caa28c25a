// The sea on the GPU: one band's cascade, the same mathematics as `shared::cascade`.
//
// Conventions (see shared/src/cascade.rs): sample (ix, iy) is stored at iy * N + ix; FFT
// index i holds the integer wavenumber m = i for i < N/2 and i - N otherwise; fields are
// unscaled inverse DFTs with the +i sign; h(k, t) = h0(k) e^{-iwt} + conj(h0(-k)) e^{iwt};
// four packed transforms: (h, dh/dx), (Dx, Dy), (dh/dy, Jxx), (Jyy, Jxy), real part first.
//
// Time reaches the GPU as whole seconds (u32) and a fraction (f32). Each mode carries the
// fractional part of its frequency in turns per second as a 64-bit fixed-point number
// (two u32, units of 2^-64 turns/s); frac(f s) is then the top 32 bits of a 64 x 32-bit
// product taken modulo 2^64, exact in integer arithmetic for any s < 2^32 s, and only the
// sub-second part f u is done in f32. Phases stay accurate to ~1e-7 turns at t = 1e9 s.

struct Params {
    n: u32,
    log2_n: u32,
    time_s: u32,
    time_frac: f32,
    dk: f32,
    lambda: f32,
    // Foam step (see shared/src/foam.rs): dt, threshold, gain, decay time, diffusion.
    dt: f32,
    foam_threshold: f32,
    foam_gain: f32,
    foam_decay_s: f32,
    foam_diffusion: f32,
    pad: f32,
}

struct Mode {
    h0: vec2<f32>,
    h0_neg_conj: vec2<f32>,
    // frac(f) in units of 2^-64 turns per second: (high word, low word).
    freq_hi: u32,
    freq_lo: u32,
    // The whole frequency, Hz, for the sub-second part.
    freq_hz: f32,
    pad: f32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> modes: array<Mode>;
// Four N x N complex fields, one after another.
@group(0) @binding(2) var<storage, read_write> fields: array<vec2<f32>>;
// Foam energy: last step's (read) and this step's (written, then copied back).
@group(0) @binding(3) var<storage, read> foam_in: array<f32>;
@group(0) @binding(4) var<storage, read_write> foam_out: array<f32>;

const TAU: f32 = 6.283185307179586;

// The high 32 bits of the 64-bit product of two u32.
fn mul_hi(a: u32, b: u32) -> u32 {
    let a0 = a & 0xffffu;
    let a1 = a >> 16u;
    let b0 = b & 0xffffu;
    let b1 = b >> 16u;
    let p00 = a0 * b0;
    let p01 = a0 * b1;
    let p10 = a1 * b0;
    let p11 = a1 * b1;
    let mid = (p00 >> 16u) + (p01 & 0xffffu) + (p10 & 0xffffu);
    return p11 + (p01 >> 16u) + (p10 >> 16u) + (mid >> 16u);
}

// The phase of a mode at the current time, in turns in [0, 1).
fn turns(m: Mode) -> f32 {
    // frac(f s) * 2^32 = top word of (F s mod 2^64), F = hi 2^32 + lo.
    let top = m.freq_hi * params.time_s + mul_hi(m.freq_lo, params.time_s);
    let whole = f32(top >> 8u) * (1.0 / 16777216.0);
    return fract(whole + m.freq_hz * params.time_frac);
}

fn cmul(a: vec2<f32>, b: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(a.x * b.x - a.y * b.y, a.x * b.y + a.y * b.x);
}

fn signed_index(i: u32) -> f32 {
    let n = params.n;
    if i < n / 2u {
        return f32(i);
    }
    return f32(i) - f32(n);
}

// Writes the four packed spectra of every mode at the current time.
@compute @workgroup_size(8, 8, 1)
fn evolve(@builtin(global_invocation_id) id: vec3<u32>) {
    let n = params.n;
    if id.x >= n || id.y >= n {
        return;
    }
    let i = id.y * n + id.x;
    let mode = modes[i];
    let phase = TAU * turns(mode);
    let e = vec2<f32>(cos(phase), -sin(phase)); // exp(-i w t)
    let h = cmul(mode.h0, e) + cmul(mode.h0_neg_conj, vec2<f32>(e.x, -e.y));
    let kx = signed_index(id.x) * params.dk;
    let ky = signed_index(id.y) * params.dk;
    let k = sqrt(kx * kx + ky * ky);
    var l = 0.0;
    if k > 0.0 {
        l = params.lambda / k;
    }
    let nn = n * n;
    fields[i] = cmul(h, vec2<f32>(1.0 - kx, 0.0));
    fields[nn + i] = cmul(h, vec2<f32>(-l * ky, l * kx));
    fields[2u * nn + i] = cmul(h, vec2<f32>(0.0, ky - l * kx * kx));
    fields[3u * nn + i] = cmul(h, vec2<f32>(-l * ky * ky, -l * kx * ky));
}

// Radix-2 Stockham inverse FFT of one line in workgroup memory (N <= 512).
var<workgroup> line: array<vec2<f32>, 1024>;

fn fft_line(base: u32, stride: u32, lid: u32) {
    let n = params.n;
    let half = n / 2u;
    for (var j = lid; j < n; j += 256u) {
        line[j] = fields[base + j * stride];
    }
    workgroupBarrier();
    var src = 0u;
    var ns = 1u;
    for (var s = 0u; s < params.log2_n; s++) {
        let dst = 512u - src;
        for (var j = lid; j < half; j += 256u) {
            let k = j % ns;
            let angle = TAU * f32(k) / f32(2u * ns); // +i: the inverse transform
            let w = vec2<f32>(cos(angle), sin(angle));
            let a = line[src + j];
            let b = cmul(line[src + j + half], w);
            let d = (j / ns) * ns * 2u + k;
            line[dst + d] = a + b;
            line[dst + d + ns] = a - b;
        }
        workgroupBarrier();
        src = dst;
        ns *= 2u;
    }
    for (var j = lid; j < n; j += 256u) {
        fields[base + j * stride] = line[src + j];
    }
}

// One workgroup per (row, field): transform along x.
@compute @workgroup_size(256, 1, 1)
fn fft_rows(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let n = params.n;
    fft_line(wg.y * n * n + wg.x * n, 1u, lid.x);
}

// One workgroup per (column, field): transform along y.
@compute @workgroup_size(256, 1, 1)
fn fft_cols(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>) {
    let n = params.n;
    fft_line(wg.y * n * n + wg.x, n, lid.x);
}

// One foam step of `dt`, from this band's Jacobian at the new time (shared::foam).
@compute @workgroup_size(8, 8, 1)
fn foam(@builtin(global_invocation_id) id: vec3<u32>) {
    let n = params.n;
    if id.x >= n || id.y >= n {
        return;
    }
    let i = id.y * n + id.x;
    let nn = n * n;
    let jxx = fields[2u * nn + i].y;
    let j3 = fields[3u * nn + i];
    let jac = (1.0 + jxx) * (1.0 + j3.x) - j3.y * j3.y;
    let dt = params.dt;
    let a = min(params.foam_diffusion * dt, 0.2);
    let fade = exp(-dt / max(params.foam_decay_s, 1e-3));
    let l = id.y * n + (id.x + n - 1u) % n;
    let r = id.y * n + (id.x + 1u) % n;
    let u = ((id.y + n - 1u) % n) * n + id.x;
    let d = ((id.y + 1u) % n) * n + id.x;
    let blur = (1.0 - 4.0 * a) * foam_in[i] + a * (foam_in[l] + foam_in[r] + foam_in[u] + foam_in[d]);
    let inject = params.foam_gain * dt * max(params.foam_threshold - jac, 0.0);
    foam_out[i] = min(fade * blur + inject, 1.0);
}
