//! eWave on the GPU ([`GpuEwave`]): the step of `swell_shared::ewave::EwaveSolver`, field for
//! field, in f32 by `shaders/ewave.wgsl`, checked against the CPU reference by
//! `swell-client ewave-bench` and `client/tests/ewave_gpu.rs`.
//!
//! One step of `dt` is one compute pass: edge damping, one forward FFT of `h + i phi`, the
//! exact operator per wavenumber with the hulls' and due explosions' exact in-step responses
//! added, two inverse FFTs (`h + i phi` and `Dx + i Dy`), then foam. The host keeps what is
//! `O(number of sources)` per step: the hulls' tracks and strengths (advanced in f64 exactly as
//! the CPU does), the queue of future explosions, and each source's phase origin, split so
//! the GPU forms `e^{-i k.x}` without f32 loss (see the shader's header). What depends on
//! `dt` alone (`cos(w dt)`, `sinc`, the edge damping factors) is built in f64 on the CPU once
//! per step size (`O(n^2)`, the first step and whenever `dt` changes); the FFT twiddles once.
//!
//! An explosion at or before the current time is injected at once, as on the CPU: its field
//! (its crater propagated over its age) is transformed back and added to `h, phi`, and the
//! displacement is rebuilt from the new `h`. Recentring shifts every field by whole cells on
//! the GPU and zero-fills the exposed strip; nothing is resampled.

use anyhow::Context;
use bytemuck::{Pod, Zeroable};
use swell_shared::ewave::{EwaveConfig, Explosion, HullSource, ModeTable, Propagator};
use wgpu::util::DeviceExt;

use crate::gpu::{read_mapped, Gpu};

/// The eWave shader's source (validated by naga in `cargo test`).
pub const EWAVE_WGSL: &str = include_str!("../../shaders/ewave.wgsl");

/// Largest grid the GPU path takes (the FFT line lives in workgroup memory).
pub const MAX_N: usize = 512;

/// Format of [`GpuEwave::surface`]: `(h, Dx, Dy, foam)` per cell.
pub const SURFACE_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba32Float;

/// Coarse phase quantum, turns: `m * coarse` is exact in f32 for `|m| <= 512`.
const COARSE: f64 = 4096.0;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Params {
    n: u32,
    log2_n: u32,
    n_hulls: u32,
    n_explosions: u32,
    dt: f32,
    gravity: f32,
    lambda: f32,
    dx: f32,
    foam: [f32; 4],
    shift: [i32; 2],
    pad: [u32; 2],
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct PassCfg {
    slab: u32,
    inverse: u32,
    scale: f32,
    pad: f32,
}

/// Offsets of the FFT pass configurations in the pass uniform buffer (256-byte aligned).
const PASS_STRIDE: u32 = 256;
/// Forward, slab 2.
const FWD_SCRATCH: u32 = 0;
/// Inverse, slabs 0 and 1.
const INV_STATE: u32 = PASS_STRIDE;
/// Inverse, slab 2.
const INV_SCRATCH: u32 = 2 * PASS_STRIDE;
/// Inverse, slab 1.
const INV_DISP: u32 = 3 * PASS_STRIDE;

/// The interactive fields read back from the GPU, `n x n` row-major f32 each.
#[derive(Debug, Clone, PartialEq)]
pub struct EwaveFields {
    /// Height, m.
    pub h: Vec<f32>,
    /// Velocity potential, m^2/s.
    pub phi: Vec<f32>,
    /// Lateral displacement along x, m.
    pub disp_x: Vec<f32>,
    /// Lateral displacement along y, m.
    pub disp_y: Vec<f32>,
    /// Foam energy in [0, 1].
    pub foam: Vec<f32>,
}

struct Pipelines {
    damp: wgpu::ComputePipeline,
    operate: wgpu::ComputePipeline,
    explode: wgpu::ComputePipeline,
    add_scratch: wgpu::ComputePipeline,
    displace: wgpu::ComputePipeline,
    rows: wgpu::ComputePipeline,
    cols: wgpu::ComputePipeline,
    foam_step: wgpu::ComputePipeline,
    foam_copy: wgpu::ComputePipeline,
    shift: wgpu::ComputePipeline,
    unshift: wgpu::ComputePipeline,
    export: wgpu::ComputePipeline,
}

/// Tessendorf's eWave solver on the GPU (see the module docs).
pub struct GpuEwave {
    device: wgpu::Device,
    queue: wgpu::Queue,
    config: EwaveConfig,
    modes: ModeTable,
    damping_profile: Vec<f64>,
    origin: [i64; 2],
    time: f64,
    steps: u64,
    hulls: Vec<HullSource>,
    pending: Vec<Explosion>,
    tables_dt: Option<f64>,
    params: wgpu::Buffer,
    bins: wgpu::Buffer,
    axis: wgpu::Buffer,
    sources: wgpu::Buffer,
    fields: wgpu::Buffer,
    foam: wgpu::Buffer,
    foam_next: wgpu::Buffer,
    bind_layout: wgpu::BindGroupLayout,
    bind: wgpu::BindGroup,
    pass_bind: wgpu::BindGroup,
    surface: wgpu::TextureView,
    surface_bind: wgpu::BindGroup,
    pipes: Pipelines,
}

impl std::fmt::Debug for GpuEwave {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuEwave")
            .field("n", &self.config.n)
            .field("origin", &self.origin)
            .field("time", &self.time)
            .field("hulls", &self.hulls.len())
            .finish()
    }
}

/// A source position as the shader's `(coarse x, coarse y, fine x, fine y)` turns of the domain.
fn phase_origin(rel: [f64; 2], length: f64) -> [f32; 4] {
    let split = |x: f64| {
        let u = x / length;
        let u = u - u.floor();
        let coarse = (u * COARSE).floor() / COARSE;
        (coarse as f32, (u - coarse) as f32)
    };
    let (cx, fx) = split(rel[0]);
    let (cy, fy) = split(rel[1]);
    [cx, cy, fx, fy]
}

impl GpuEwave {
    /// A solver at rest at time 0 with cell (0, 0) at world cell `origin`, on `gpu`'s device.
    /// The configuration is checked as the CPU solver checks it, and `n` must be at most
    /// [`MAX_N`].
    pub fn new(gpu: &Gpu, config: EwaveConfig, origin: [i64; 2]) -> anyhow::Result<GpuEwave> {
        config.validate().context("eWave configuration")?;
        let n = config.n;
        anyhow::ensure!(n <= MAX_N, "eWave n = {n}: the GPU path takes n <= {MAX_N}");
        let device = gpu.device.clone();
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("ewave"),
            source: wgpu::ShaderSource::Wgsl(EWAVE_WGSL.into()),
        });
        let entry = |binding, ty| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer { ty, has_dynamic_offset: false, min_binding_size: None },
            count: None,
        };
        let ro = wgpu::BufferBindingType::Storage { read_only: true };
        let rw = wgpu::BufferBindingType::Storage { read_only: false };
        let bind_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("ewave"),
            entries: &[
                entry(0, wgpu::BufferBindingType::Uniform),
                entry(1, ro),
                entry(2, ro),
                entry(3, ro),
                entry(4, rw),
                entry(5, rw),
                entry(6, rw),
            ],
        });
        let pass_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("ewave pass"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: true,
                    min_binding_size: wgpu::BufferSize::new(std::mem::size_of::<PassCfg>() as u64),
                },
                count: None,
            }],
        });
        let surface_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("ewave surface"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::StorageTexture {
                    access: wgpu::StorageTextureAccess::WriteOnly,
                    format: SURFACE_FORMAT,
                    view_dimension: wgpu::TextureViewDimension::D2,
                },
                count: None,
            }],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("ewave"),
            bind_group_layouts: &[Some(&bind_layout), Some(&pass_layout), Some(&surface_layout)],
            immediate_size: 0,
        });
        let pipeline = |entry: &str| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: Some(&layout),
                module: &module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            })
        };
        let pipes = Pipelines {
            damp: pipeline("damp"),
            operate: pipeline("operate"),
            explode: pipeline("explode"),
            add_scratch: pipeline("add_scratch"),
            displace: pipeline("displace"),
            rows: pipeline("fft_rows"),
            cols: pipeline("fft_cols"),
            foam_step: pipeline("foam_step"),
            foam_copy: pipeline("foam_copy"),
            shift: pipeline("shift"),
            unshift: pipeline("unshift"),
            export: pipeline("export_surface"),
        };
        let surface = device
            .create_texture(&wgpu::TextureDescriptor {
                label: Some("ewave surface"),
                size: wgpu::Extent3d { width: n as u32, height: n as u32, depth_or_array_layers: 1 },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: SURFACE_FORMAT,
                usage: wgpu::TextureUsages::STORAGE_BINDING | wgpu::TextureUsages::TEXTURE_BINDING,
                view_formats: &[],
            })
            .create_view(&Default::default());
        let surface_bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("ewave surface"),
            layout: &surface_layout,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: wgpu::BindingResource::TextureView(&surface) }],
        });
        let scale = 1.0 / (n * n) as f32;
        let mut cfgs = vec![0u8; 4 * PASS_STRIDE as usize];
        for (offset, cfg) in [
            (FWD_SCRATCH, PassCfg { slab: 2, inverse: 0, scale: 1.0, pad: 0.0 }),
            (INV_STATE, PassCfg { slab: 0, inverse: 1, scale, pad: 0.0 }),
            (INV_SCRATCH, PassCfg { slab: 2, inverse: 1, scale, pad: 0.0 }),
            (INV_DISP, PassCfg { slab: 1, inverse: 1, scale, pad: 0.0 }),
        ] {
            let o = offset as usize;
            cfgs[o..o + std::mem::size_of::<PassCfg>()].copy_from_slice(bytemuck::bytes_of(&cfg));
        }
        let pass_buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("ewave passes"),
            contents: &cfgs,
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let pass_bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("ewave pass"),
            layout: &pass_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer: &pass_buf,
                    offset: 0,
                    size: wgpu::BufferSize::new(std::mem::size_of::<PassCfg>() as u64),
                }),
            }],
        });
        let buffer = |label, size: usize, usage| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: size as u64,
                usage,
                mapped_at_creation: false,
            })
        };
        let storage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC;
        let params = buffer(
            "ewave params",
            std::mem::size_of::<Params>(),
            wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        );
        let bins = buffer("ewave bins", 16 * n * n, storage);
        let axis = buffer("ewave axis", 16 * n, storage);
        let sources = buffer("ewave sources", 16 * 64, storage);
        let fields = buffer("ewave fields", 4 * 8 * n * n, storage);
        let foam = buffer("ewave foam", 4 * n * n, storage);
        let foam_next = buffer("ewave foam next", 4 * n * n, storage);
        let bind =
            Self::bind_group(&device, &bind_layout, [&params, &bins, &axis, &sources, &fields, &foam, &foam_next]);
        let modes = ModeTable::new(n, config.dx, config.depth, config.gravity);
        let damping_profile = config.damping.profile(n);
        Ok(GpuEwave {
            device,
            queue: gpu.queue.clone(),
            config,
            modes,
            damping_profile,
            origin,
            time: 0.0,
            steps: 0,
            hulls: Vec::new(),
            pending: Vec::new(),
            tables_dt: None,
            params,
            bins,
            axis,
            sources,
            fields,
            foam,
            foam_next,
            bind_layout,
            bind,
            pass_bind,
            surface,
            surface_bind,
            pipes,
        })
    }

    fn bind_group(device: &wgpu::Device, layout: &wgpu::BindGroupLayout, b: [&wgpu::Buffer; 7]) -> wgpu::BindGroup {
        let entries: Vec<wgpu::BindGroupEntry<'_>> = b
            .iter()
            .enumerate()
            .map(|(i, buf)| wgpu::BindGroupEntry { binding: i as u32, resource: buf.as_entire_binding() })
            .collect();
        device.create_bind_group(&wgpu::BindGroupDescriptor { label: Some("ewave"), layout, entries: &entries })
    }

    /// The configuration.
    pub fn config(&self) -> &EwaveConfig {
        &self.config
    }
    /// Solver time, s.
    pub fn time(&self) -> f64 {
        self.time
    }
    /// Steps run so far.
    pub fn steps_run(&self) -> u64 {
        self.steps
    }
    /// World cell coordinate of grid cell (0, 0).
    pub fn origin(&self) -> [i64; 2] {
        self.origin
    }
    /// Hull sources (advanced along their velocity by each step, as on the CPU).
    pub fn hulls(&self) -> &[HullSource] {
        &self.hulls
    }
    /// Hull sources, to update from ship tracks; non-finite or degenerate hulls are ignored.
    pub fn hulls_mut(&mut self) -> &mut Vec<HullSource> {
        &mut self.hulls
    }
    /// Explosions queued for a future time.
    pub fn pending_explosions(&self) -> &[Explosion] {
        &self.pending
    }
    /// `(h, Dx, Dy, foam)` per cell ([`SURFACE_FORMAT`], `n x n`, cell (i, j) at texel
    /// (i, j)), rewritten by every step, injection and recentring: what the renderer samples.
    pub fn surface(&self) -> &wgpu::TextureView {
        &self.surface
    }

    /// Removes every hull and explosion and zeroes every field, keeping the grid's origin:
    /// the layer starts again at `time` (s, the caller's clock).
    pub fn reset(&mut self, time: f64) {
        self.hulls.clear();
        self.pending.clear();
        self.time = time;
        let mut encoder = self.device.create_command_encoder(&Default::default());
        encoder.clear_buffer(&self.fields, 0, None);
        encoder.clear_buffer(&self.foam, 0, None);
        self.queue.submit([encoder.finish()]);
    }

    /// Adds a hull (rejected if invalid).
    pub fn add_hull(&mut self, hull: HullSource) -> anyhow::Result<usize> {
        anyhow::ensure!(hull.is_valid(), "hull source with a non-finite value or a non-positive size: {hull:?}");
        self.hulls.push(hull);
        Ok(self.hulls.len() - 1)
    }

    fn relative(&self, p: [f64; 2]) -> [f64; 2] {
        let dx = self.config.dx;
        [p[0] - self.origin[0] as f64 * dx, p[1] - self.origin[1] as f64 * dx]
    }

    fn params(&self, dt: f64, n_hulls: usize, n_explosions: usize, shift: [i32; 2]) -> Params {
        let n = self.config.n as u32;
        let f = &self.config.foam;
        Params {
            n,
            log2_n: n.trailing_zeros(),
            n_hulls: n_hulls as u32,
            n_explosions: n_explosions as u32,
            dt: dt as f32,
            gravity: self.config.gravity as f32,
            lambda: self.config.choppiness as f32,
            dx: self.config.dx as f32,
            foam: [f.threshold, f.gain, f.decay_s, f.diffusion],
            shift,
            pad: [0; 2],
        }
    }

    /// The per-bin operator and per-axis damping of a step of `dt`, in f64, uploaded as f32.
    fn ensure_tables(&mut self, dt: f64) {
        if self.tables_dt == Some(dt) {
            return;
        }
        let n = self.config.n;
        let g = self.config.gravity;
        let bins: Vec<[f32; 4]> = (0..n * n)
            .map(|idx| {
                let (w, a) = (self.modes.omega[idx], self.modes.a[idx]);
                let p = Propagator::new(w, a, g, dt);
                [p.c as f32, p.sh as f32, p.sp as f32, w as f32]
            })
            .collect();
        let axis: Vec<[f32; 4]> = (0..n)
            .map(|j| {
                let angle = std::f64::consts::TAU * j as f64 / n as f64;
                let damp = (-self.damping_profile[j] * dt).exp();
                [angle.cos() as f32, angle.sin() as f32, damp as f32, self.modes.k1[j] as f32]
            })
            .collect();
        self.queue.write_buffer(&self.bins, 0, bytemuck::cast_slice(&bins));
        self.queue.write_buffer(&self.axis, 0, bytemuck::cast_slice(&axis));
        self.tables_dt = Some(dt);
    }

    /// Uploads the sources (hulls first, then explosions with their ages), growing the
    /// buffer when needed.
    fn upload_sources(&mut self, hulls: &[[[f32; 4]; 4]], explosions: &[[[f32; 4]; 2]]) {
        let mut data: Vec<[f32; 4]> = Vec::with_capacity(4 * hulls.len() + 2 * explosions.len() + 1);
        data.extend(hulls.iter().flatten());
        data.extend(explosions.iter().flatten());
        if data.is_empty() {
            return;
        }
        let bytes = (16 * data.len()) as u64;
        if bytes > self.sources.size() {
            self.sources = self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("ewave sources"),
                size: bytes.next_power_of_two(),
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            self.bind = Self::bind_group(
                &self.device,
                &self.bind_layout,
                [&self.params, &self.bins, &self.axis, &self.sources, &self.fields, &self.foam, &self.foam_next],
            );
        }
        self.queue.write_buffer(&self.sources, 0, bytemuck::cast_slice(&data));
    }

    fn explosion_record(&self, e: &Explosion, age: f64) -> [[f32; 4]; 2] {
        let amp = e.amplitude(&self.modes, self.config.density);
        let pos = phase_origin(self.relative(e.position), self.config.n as f64 * self.config.dx);
        [pos, [amp as f32, (e.radius / 2.0) as f32, age as f32, 0.0]]
    }

    fn hull_record(&self, h: &HullSource, dt: f64) -> [[f32; 4]; 4] {
        let dx = self.config.dx;
        let (sl, sb) = (h.length / 4.0, h.beam / 4.0);
        let norm = std::f64::consts::TAU * sl * sb / (dx * dx);
        let pos = phase_origin(self.relative(h.position), self.config.n as f64 * dx);
        [
            pos,
            [h.velocity[0] as f32, h.velocity[1] as f32, h.heading.cos() as f32, h.heading.sin() as f32],
            [sl as f32, sb as f32, (-self.config.gravity * norm) as f32, h.strength as f32],
            [(h.strength_rate * dt) as f32, 0.0, 0.0, 0.0],
        ]
    }

    /// Adds an explosion. One at or before the current time is injected now with its
    /// evolution over `time() - e.time` already applied; a future one is queued and injected
    /// exactly inside the step that reaches it (as `EwaveSolver::add_explosion`).
    pub fn add_explosion(&mut self, e: Explosion) -> anyhow::Result<()> {
        anyhow::ensure!(e.is_valid(), "explosion with a non-finite value, radius <= 0 or energy < 0: {e:?}");
        if e.time > self.time {
            self.pending.push(e);
            return Ok(());
        }
        let record = self.explosion_record(&e, self.time - e.time);
        let dt = self.tables_dt.unwrap_or(0.0);
        self.ensure_tables(dt);
        self.upload_sources(&[], &[record]);
        let p = self.params(dt, 0, 1, [0, 0]);
        self.queue.write_buffer(&self.params, 0, bytemuck::bytes_of(&p));
        let mut encoder = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            pass.set_bind_group(0, &self.bind, &[]);
            pass.set_bind_group(1, &self.pass_bind, &[FWD_SCRATCH]);
            pass.set_bind_group(2, &self.surface_bind, &[]);
            self.cells(&mut pass, &self.pipes.explode);
            self.fft(&mut pass, INV_SCRATCH, 1);
            self.cells(&mut pass, &self.pipes.add_scratch);
            self.fft(&mut pass, FWD_SCRATCH, 1);
            self.cells(&mut pass, &self.pipes.displace);
            self.fft(&mut pass, INV_DISP, 1);
            self.cells(&mut pass, &self.pipes.export);
        }
        self.queue.submit([encoder.finish()]);
        Ok(())
    }

    fn cells(&self, pass: &mut wgpu::ComputePass<'_>, pipeline: &wgpu::ComputePipeline) {
        let g = (self.config.n as u32).div_ceil(8);
        pass.set_pipeline(pipeline);
        pass.dispatch_workgroups(g, g, 1);
    }

    fn fft(&self, pass: &mut wgpu::ComputePass<'_>, cfg: u32, slabs: u32) {
        let n = self.config.n as u32;
        pass.set_bind_group(1, &self.pass_bind, &[cfg]);
        pass.set_pipeline(&self.pipes.rows);
        pass.dispatch_workgroups(n, slabs, 1);
        pass.set_pipeline(&self.pipes.cols);
        pass.dispatch_workgroups(n, slabs, 1);
    }

    /// Advances by `dt` seconds (0 is a no-op; negative or non-finite is an error).
    pub fn step(&mut self, dt: f64) -> anyhow::Result<()> {
        let mut encoder = self.device.create_command_encoder(&Default::default());
        self.encode_step(dt, &mut encoder, None)?;
        self.queue.submit([encoder.finish()]);
        Ok(())
    }

    /// Records one step of `dt` into `encoder` as a single compute pass (with `timestamps`
    /// written at its start and end when given) and advances the host-side state; the caller
    /// submits. Errors as [`GpuEwave::step`].
    pub fn encode_step(
        &mut self,
        dt: f64,
        encoder: &mut wgpu::CommandEncoder,
        timestamps: Option<wgpu::ComputePassTimestampWrites<'_>>,
    ) -> anyhow::Result<()> {
        anyhow::ensure!(dt.is_finite() && dt >= 0.0, "eWave time step {dt} s (must be finite and >= 0)");
        if dt == 0.0 {
            return Ok(());
        }
        let t_end = self.time + dt;
        self.ensure_tables(dt);
        let hulls: Vec<[[f32; 4]; 4]> =
            self.hulls.iter().filter(|h| h.is_valid()).map(|h| self.hull_record(h, dt)).collect();
        let due: Vec<[[f32; 4]; 2]> =
            self.pending.iter().filter(|e| e.time <= t_end).map(|e| self.explosion_record(e, t_end - e.time)).collect();
        self.pending.retain(|e| e.time > t_end);
        self.upload_sources(&hulls, &due);
        let p = self.params(dt, hulls.len(), due.len(), [0, 0]);
        self.queue.write_buffer(&self.params, 0, bytemuck::bytes_of(&p));
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("ewave step"),
                timestamp_writes: timestamps,
            });
            pass.set_bind_group(0, &self.bind, &[]);
            pass.set_bind_group(1, &self.pass_bind, &[FWD_SCRATCH]);
            pass.set_bind_group(2, &self.surface_bind, &[]);
            self.cells(&mut pass, &self.pipes.damp);
            self.fft(&mut pass, FWD_SCRATCH, 1);
            self.cells(&mut pass, &self.pipes.operate);
            self.fft(&mut pass, INV_STATE, 2);
            self.cells(&mut pass, &self.pipes.foam_step);
            self.cells(&mut pass, &self.pipes.foam_copy);
            self.cells(&mut pass, &self.pipes.export);
        }
        for hull in self.hulls.iter_mut().filter(|h| h.is_valid()) {
            hull.position[0] += hull.velocity[0] * dt;
            hull.position[1] += hull.velocity[1] * dt;
            hull.strength += hull.strength_rate * dt;
        }
        self.time = t_end;
        self.steps += 1;
        Ok(())
    }

    /// Moves the grid so that cell (0, 0) is world cell `(cell_x, cell_y)`: every field
    /// shifted by whole cells, newly exposed cells zeroed (as `EwaveSolver::recentre`).
    pub fn recentre(&mut self, cell_x: i64, cell_y: i64) {
        let n = self.config.n as i128;
        let clamp = |s: i128| s.clamp(-n, n) as i32;
        let sx = clamp(cell_x as i128 - self.origin[0] as i128);
        let sy = clamp(cell_y as i128 - self.origin[1] as i128);
        self.origin = [cell_x, cell_y];
        if sx == 0 && sy == 0 {
            return;
        }
        let p = self.params(self.tables_dt.unwrap_or(0.0), 0, 0, [sx, sy]);
        self.queue.write_buffer(&self.params, 0, bytemuck::bytes_of(&p));
        let mut encoder = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            pass.set_bind_group(0, &self.bind, &[]);
            pass.set_bind_group(1, &self.pass_bind, &[FWD_SCRATCH]);
            pass.set_bind_group(2, &self.surface_bind, &[]);
            self.cells(&mut pass, &self.pipes.shift);
            self.cells(&mut pass, &self.pipes.unshift);
            self.cells(&mut pass, &self.pipes.export);
        }
        self.queue.submit([encoder.finish()]);
    }

    /// Waits for the GPU and reads every field back.
    pub fn read(&self) -> anyhow::Result<EwaveFields> {
        let nn = self.config.n * self.config.n;
        let (fields_bytes, foam_bytes) = ((16 * nn) as u64, (4 * nn) as u64);
        let readback = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("ewave readback"),
            size: fields_bytes + foam_bytes,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut encoder = self.device.create_command_encoder(&Default::default());
        encoder.copy_buffer_to_buffer(&self.fields, 0, &readback, 0, fields_bytes);
        encoder.copy_buffer_to_buffer(&self.foam, 0, &readback, fields_bytes, foam_bytes);
        self.queue.submit([encoder.finish()]);
        let all: Vec<f32> = read_mapped(&self.device, &readback)?;
        let (slabs, foam) = all.split_at(4 * nn);
        let part = |slab: usize, c: usize| (0..nn).map(|i| slabs[2 * (slab * nn + i) + c]).collect::<Vec<f32>>();
        Ok(EwaveFields { h: part(0, 0), phi: part(0, 1), disp_x: part(1, 0), disp_y: part(1, 1), foam: foam.to_vec() })
    }

    /// Waits until the GPU has finished all submitted work.
    pub fn wait(&self) -> anyhow::Result<()> {
        self.device.poll(wgpu::PollType::wait_indefinitely())?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The split phase origin rebuilds `m x / L` (mod 1) to f32 rounding for every bin, and
    /// its coarse part is a multiple of 2^-12, so the GPU's `m * coarse` is exact. The fine
    /// part (< 2^-12) carries f32 rounding 2^-36, times |m| <= 512: under 1e-8 turns.
    #[test]
    fn phase_origin_is_exact_to_f32_rounding() {
        let length = 128.0;
        for &x in &[0.0, 3.7, -1234.56789, 1.0e7 + 0.123, 127.999_999] {
            let [c, _, f, _] = phase_origin([x, 0.0], length);
            assert_eq!((f64::from(c) * COARSE).fract(), 0.0, "coarse part of {x}");
            for m in [-512i32, -63, -1, 1, 7, 511] {
                let want = (f64::from(m) * x / length).rem_euclid(1.0);
                let got = (f64::from(m) * f64::from(c)).rem_euclid(1.0) + f64::from(m) * f64::from(f);
                let err = (got - want).rem_euclid(1.0);
                let err = err.min(1.0 - err);
                assert!(err < 1e-8, "x = {x}, m = {m}: {err:e} turns");
            }
        }
    }
}
