//! The sea renderer: the GPU cascades drawn with the talk's lighting, into any texture view
//! (a window's surface or an offscreen image), in the manner of wgpu's examples
//! (`new`, `resize`, `update`, `render`).

use bytemuck::{Pod, Zeroable};
use glam::{Mat4, Vec3};
use swell_shared::{WorldParams, WorldTime};

use swell_shared::planner::RolePlan;

use crate::bindings::{self, Slot};
use crate::gpu::{Gpu, GpuCounters, GpuSea};
use crate::interactive::{InteractiveWaves, LayerOptions, MAX_REGIONS};
use crate::ships::{ShipDraw, ShipLayer};
use crate::sky::{cloud_cover_for_wind, sky_uniform, turbidity_for_wind, SkyUniform};
use crate::sprays::{SprayLayer, SprayStep};
use crate::timing::PassTimer;

/// The timed spans of a frame: the cascades (evolution, FFTs, foam), the spray step, the
/// draw of sky, sea, ships and spray, and the panel.
pub const SPANS: &[&str] = &["sea compute", "sprays", "sea draw", "ui"];

/// Where the camera is and where the sun is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// Camera position, m (z up).
    pub camera: [f64; 3],
    /// Heading of the view, rad from +x.
    pub yaw: f64,
    /// Pitch of the view, rad (negative looks down).
    pub pitch: f64,
    /// Roll of the view about its direction, rad: positive rolls the camera's right side down,
    /// as a deck heeling to starboard carries it (the ships' roll convention).
    pub roll: f64,
    /// Vertical field of view, rad.
    pub fov_y: f64,
    /// Sun elevation above the horizon, rad.
    pub sun_elevation: f64,
    /// Sun azimuth, rad from +x.
    pub sun_azimuth: f64,
    /// Exposure of the tone map.
    pub exposure: f64,
}

impl Default for View {
    fn default() -> Self {
        View {
            camera: [-90.0, -35.0, 12.0],
            yaw: 0.35,
            pitch: -0.12,
            roll: 0.0,
            fov_y: 50f64.to_radians(),
            sun_elevation: 25f64.to_radians(),
            sun_azimuth: 0.6,
            exposure: 0.8,
        }
    }
}

impl View {
    /// The view from `camera` toward `target` (m), other settings as `self`.
    pub fn looking_at(self, camera: [f64; 3], target: [f64; 3]) -> View {
        let d = [target[0] - camera[0], target[1] - camera[1], target[2] - camera[2]];
        let h = (d[0] * d[0] + d[1] * d[1]).sqrt();
        View { camera, yaw: d[1].atan2(d[0]), pitch: d[2].atan2(h), roll: 0.0, ..self }
    }
}

/// One band's geometry and slope variance (`Band` in `shaders/common/frame.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub(crate) struct BandUniform {
    pub(crate) geom: [f32; 4],
    pub(crate) slope_var: [f32; 4],
}

/// Hulls the water stays out of and that leave a turbulent wake (white water and a slick,
/// `turbulent_wake` in `shaders/common/sea_sample.wgsl`), nearest the camera first.
pub const MAX_HULLS: usize = 8;

/// The frame uniform (`Frame` in `shaders/common/frame.wgsl`; a unit test checks every
/// member's offset against naga's layout of the composed shader).
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub(crate) struct FrameUniform {
    pub(crate) view_proj: [[f32; 4]; 4],
    pub(crate) inv_view_proj: [[f32; 4]; 4],
    pub(crate) camera: [f32; 4],
    pub(crate) sun_dir: [f32; 4],
    pub(crate) grid: [f32; 4],
    pub(crate) scatter_k: [f32; 4],
    pub(crate) scatter_color: [f32; 4],
    pub(crate) foam_color: [f32; 4],
    pub(crate) misc: [f32; 4],
    pub(crate) sky: SkyUniform,
    pub(crate) bands: [BandUniform; 4],
    /// Interactive waves: cell size, m; cells per side; border fade width, cells; regions.
    pub(crate) ewave: [f32; 4],
    /// Per region: world x, y of cell (0, 0), m; active; unused.
    pub(crate) regions: [[f32; 4]; MAX_REGIONS],
    /// Per hull: (x, y, cos heading, sin heading), (half length, half beam, deck above keel,
    /// keel z), (speed m/s, unused, yaw rate rad/s, unused).
    pub(crate) hulls: [[f32; 4]; 3 * MAX_HULLS],
}

const RINGS: u32 = 256;
const SPOKES: u32 = 256;
/// Depth format of the renderer.
pub const DEPTH: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// Draws a world's sea.
pub struct SeaRenderer {
    pub(crate) sea: GpuSea,
    frame: wgpu::Buffer,
    frame_bind: wgpu::BindGroup,
    band_bind: wgpu::BindGroup,
    band_layout: wgpu::BindGroupLayout,
    sky: wgpu::RenderPipeline,
    sea_pipeline: wgpu::RenderPipeline,
    ships: ShipLayer,
    /// The interactive-wave layer (wakes and explosions) the sea shader adds.
    pub(crate) interactive: InteractiveWaves,
    sprays: Option<SprayLayer>,
    sprays_enabled: bool,
    /// The projection's x and y scale, for the spray discs.
    proj_scale: [f32; 2],
    /// Direction the wind blows towards (rad) and its speed (m/s): the first spectrum's.
    wind: (f32, f32),
    /// Turbidity of the air (from the wind: a gale's haze).
    turbidity: f64,
    /// Cloud cover (from the wind: a gale's overcast).
    cloud: f64,
    /// The bits of the sun's elevation, the turbidity and the cloud cover that
    /// `uniform.sky` was built for (an overcast sky integrates its hemisphere, 38 us, so
    /// it is built again only when one of them changes).
    sky_for: Option<[u64; 3]>,
    depth: wgpu::TextureView,
    size: (u32, u32),
    uniform: FrameUniform,
    pub(crate) last_time: Option<WorldTime>,
    timer: Option<PassTimer>,
}

impl std::fmt::Debug for SeaRenderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SeaRenderer").field("sea", &self.sea).field("size", &self.size).finish()
    }
}

fn depth_view(device: &wgpu::Device, (w, h): (u32, u32)) -> wgpu::TextureView {
    device
        .create_texture(&wgpu::TextureDescriptor {
            label: Some("depth"),
            size: wgpu::Extent3d { width: w.max(1), height: h.max(1), depth_or_array_layers: 1 },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: DEPTH,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            view_formats: &[],
        })
        .create_view(&Default::default())
}

/// Direction the wind blows towards (rad) and its speed (m/s): the first spectrum's.
fn wind_of(world: &WorldParams) -> (f32, f32) {
    world.spectra.first().map_or((0.0, 0.0), |s| (s.wind_dir_rad as f32, s.wind_speed_mps as f32))
}

/// The band fields and foam of `sea` as the render shader's group 1: ranges of the cascade's
/// shared buffers, one per band, and the interactive waves' surface.
fn band_bind_group(
    device: &wgpu::Device,
    layout: &wgpu::BindGroupLayout,
    sea: &GpuSea,
    interactive: &InteractiveWaves,
) -> wgpu::BindGroup {
    // Bands beyond the world's count bind band 0's range and are disabled in the uniform.
    let band = |i: usize| &sea.bands[i.min(sea.bands.len() - 1)];
    let mut resources: Vec<wgpu::BindingResource<'_>> =
        (0..4).map(|i| bindings::range(&sea.fields, band(i).fields_range.0, band(i).fields_range.1)).collect();
    resources.extend((0..4).map(|i| bindings::range(&sea.foam, band(i).foam_range.0, band(i).foam_range.1)));
    resources.push(wgpu::BindingResource::TextureView(interactive.ewave().surface()));
    bindings::group(device, "bands", layout, &resources)
}

/// Each band's geometry and slope variance in the frame uniform; bands the world lacks off.
fn set_band_uniforms(uniform: &mut FrameUniform, sea: &GpuSea) {
    uniform.bands = [BandUniform::zeroed(); 4];
    for (i, b) in sea.bands.iter().enumerate() {
        uniform.bands[i] = BandUniform {
            geom: [b.spec.patch_m as f32, b.spec.n as f32, 30.0 * b.spec.patch_m as f32, 1.0],
            slope_var: [b.slope_var[0], b.slope_var[1], b.slope_var[2], 0.0],
        };
    }
}

impl SeaRenderer {
    /// A renderer that runs a client plan (`swell_shared::planner`): its bands at their
    /// sizes, foam only if planned; bands planned as roughness enter the lighting by their
    /// slope moments alone, as the shader treats any band below the pixel footprint.
    pub fn with_plan(
        gpu: Gpu,
        world: &WorldParams,
        plan: &RolePlan,
        format: wgpu::TextureFormat,
        size: (u32, u32),
    ) -> anyhow::Result<Self> {
        let sea = GpuSea::with_bands(gpu, world, &plan.bands, plan.foam)?;
        let device = &sea.gpu.device;
        let module = sea.gpu.shader("sea_render", crate::shaders::source("sea_render.wgsl"));
        // Compute too: the spray step samples the same frame and bands.
        let vf = wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT | wgpu::ShaderStages::COMPUTE;
        let frame_layout = bindings::layout(device, "frame", vf, &[Slot::Uniform]);
        let mut band_slots = vec![Slot::Storage; 8];
        band_slots.push(Slot::Texture2dArray);
        let band_layout = bindings::layout(device, "bands", vf, &band_slots);
        let interactive = InteractiveWaves::with_options(&sea.gpu, LayerOptions::WINDOW.for_world(world))?;
        let layout = bindings::pipeline_layout(device, "render", &[Some(&frame_layout), Some(&band_layout)]);
        let frame = bindings::uniform_buffer::<FrameUniform>(device, "frame");
        let frame_bind = bindings::group(device, "frame", &frame_layout, &[frame.as_entire_binding()]);
        let band_bind = band_bind_group(device, &band_layout, &sea, &interactive);
        let pipeline = |vs: &str, fs: &str, depth_write: bool| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(vs),
                layout: Some(&layout),
                vertex: wgpu::VertexState {
                    module: &module,
                    entry_point: Some(vs),
                    compilation_options: Default::default(),
                    buffers: &[],
                },
                primitive: wgpu::PrimitiveState::default(),
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH,
                    depth_write_enabled: Some(depth_write),
                    depth_compare: Some(if depth_write {
                        wgpu::CompareFunction::Less
                    } else {
                        wgpu::CompareFunction::Always
                    }),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: Default::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &module,
                    entry_point: Some(fs),
                    compilation_options: Default::default(),
                    targets: &[Some(format.into())],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let sky = pipeline("vs_sky", "fs_sky", false);
        let sea_pipeline = pipeline("vs_sea", "fs_sea", true);
        let ships = ShipLayer::new(&sea.gpu, &frame_layout, &band_layout, format, DEPTH);
        // Spray needs nine storage buffers in its compute stage; without them, no spray.
        let sprays = sea
            .gpu
            .has_spray_limits()
            .then(|| SprayLayer::new(device, &module, &frame_layout, &band_layout, format, DEPTH));
        let depth = depth_view(device, size);
        let mut uniform = FrameUniform::zeroed();
        set_band_uniforms(&mut uniform, &sea);
        // Roughness-only bands: disabled slots (no fields) that keep their slope moments.
        for (slot, (_, m)) in (sea.bands.len()..4).zip(plan.roughness_bands()) {
            uniform.bands[slot].slope_var = [m[0] as f32, m[1] as f32, m[2] as f32, 0.0];
        }
        let timer = PassTimer::new(&sea.gpu.device, &sea.gpu.queue, SPANS);
        Ok(SeaRenderer {
            sea,
            frame,
            frame_bind,
            band_bind,
            band_layout,
            sky,
            sea_pipeline,
            ships,
            interactive,
            sprays,
            sprays_enabled: plan.spray,
            proj_scale: [1.0, 1.0],
            wind: wind_of(world),
            turbidity: turbidity_for_wind(f64::from(wind_of(world).1)),
            cloud: cloud_cover_for_wind(f64::from(wind_of(world).1)),
            sky_for: None,
            depth,
            size,
            uniform,
            last_time: None,
            timer,
        })
    }

    /// Replaces the world (an edit the server applied) and runs `plan` for it: new cascades
    /// on the same device; foam starts again from calm water.
    pub fn set_world(&mut self, world: &WorldParams, plan: &RolePlan) -> anyhow::Result<()> {
        self.sea = GpuSea::with_bands(self.sea.gpu.clone(), world, &plan.bands, plan.foam)?;
        // New water (depth, choppiness): the interactive waves start again on it.
        let options = self.interactive.options().for_world(world);
        if options != self.interactive.options() {
            self.interactive = InteractiveWaves::with_options(&self.sea.gpu, options)?;
        }
        self.band_bind = band_bind_group(&self.sea.gpu.device, &self.band_layout, &self.sea, &self.interactive);
        set_band_uniforms(&mut self.uniform, &self.sea);
        for (slot, (_, m)) in (self.sea.bands.len()..4).zip(plan.roughness_bands()) {
            self.uniform.bands[slot].slope_var = [m[0] as f32, m[1] as f32, m[2] as f32, 0.0];
        }
        self.sprays_enabled = plan.spray;
        self.wind = wind_of(world);
        self.turbidity = turbidity_for_wind(f64::from(self.wind.1));
        self.cloud = cloud_cover_for_wind(f64::from(self.wind.1));
        self.queue().write_buffer(&self.frame, 0, bytemuck::bytes_of(&self.uniform));
        self.last_time = None;
        Ok(())
    }

    /// The device.
    pub fn device(&self) -> &wgpu::Device {
        &self.sea.gpu.device
    }

    /// The queue.
    pub fn queue(&self) -> &wgpu::Queue {
        &self.sea.gpu.queue
    }

    /// The adapter's description.
    pub fn adapter(&self) -> &str {
        self.sea.adapter()
    }

    /// The GPU work recorded so far.
    pub fn counters(&self) -> GpuCounters {
        self.sea.counters()
    }

    /// Resizes the depth buffer.
    pub fn resize(&mut self, size: (u32, u32)) {
        self.size = size;
        self.depth = depth_view(self.device(), size);
    }

    /// Sets the camera and the sun.
    pub fn update(&mut self, view: &View) {
        let (w, h) = (self.size.0.max(1) as f64, self.size.1.max(1) as f64);
        let aspect = w / h;
        let eye = Vec3::new(view.camera[0] as f32, view.camera[1] as f32, view.camera[2] as f32);
        let dir = Vec3::new(
            (view.yaw.cos() * view.pitch.cos()) as f32,
            (view.yaw.sin() * view.pitch.cos()) as f32,
            view.pitch.sin() as f32,
        );
        let right = dir.cross(Vec3::Z).normalize_or(Vec3::X);
        let up = right.cross(dir);
        let (sr, cr) = (view.roll as f32).sin_cos();
        let view_m = Mat4::look_to_rh(eye, dir, up * cr + right * sr);
        let proj = Mat4::perspective_rh(view.fov_y as f32, aspect as f32, 0.2, 40_000.0);
        self.proj_scale = [proj.x_axis.x, proj.y_axis.y];
        let vp = proj * view_m;
        let half_h = ((view.fov_y / 2.0).tan() * aspect).atan();
        let sun = [
            (view.sun_azimuth.cos() * view.sun_elevation.cos()) as f32,
            (view.sun_azimuth.sin() * view.sun_elevation.cos()) as f32,
            view.sun_elevation.sin() as f32,
        ];
        let u = &mut self.uniform;
        u.view_proj = vp.to_cols_array_2d();
        u.inv_view_proj = vp.inverse().to_cols_array_2d();
        u.camera = [eye.x, eye.y, eye.z, (view.fov_y / h) as f32];
        let sky_for = [view.sun_elevation.to_bits(), self.turbidity.to_bits(), self.cloud.to_bits()];
        if self.sky_for != Some(sky_for) {
            u.sky = sky_uniform(view.sun_elevation, self.turbidity, self.cloud);
            self.sky_for = Some(sky_for);
        }
        u.sun_dir = [sun[0], sun[1], sun[2], 1.0];
        // The grid's wedge covers the view, and widens to a full circle as the camera looks
        // down (the ground under a steep view reaches behind the camera's heading).
        let wedge = half_h + 0.35 + 3.0 * (-view.pitch - 0.35).max(0.0);
        u.grid = [view.yaw as f32, wedge.min(std::f64::consts::PI) as f32, 0.5, 20_000.0];
        u.scatter_k = [1.5, 0.18, 0.03, 0.4];
        u.scatter_color = [0.02, 0.12, 0.13, 0.0];
        u.foam_color = [0.85, 0.88, 0.9, 0.25];
        u.misc = [RINGS as f32, SPOKES as f32, view.exposure as f32, u.misc[3]];
        self.queue().write_buffer(&self.frame, 0, bytemuck::bytes_of(&self.uniform));
    }

    /// Sets the ships to draw (any number), and the hulls nearest the camera that the water
    /// stays out of and that leave a turbulent wake (at most [`MAX_HULLS`]).
    pub fn set_ships(&mut self, ships: &[ShipDraw]) {
        let (dir, speed) = self.wind;
        let wind = [dir.cos() * speed, dir.sin() * speed];
        self.ships.set(&self.sea.gpu.device, &self.sea.gpu.queue, ships, wind);
        let cam = self.uniform.camera;
        let d2 = |s: &ShipDraw| (s.position[0] as f32 - cam[0]).powi(2) + (s.position[1] as f32 - cam[1]).powi(2);
        let mut near: Vec<&ShipDraw> =
            ships.iter().filter(|s| s.size.iter().chain(&s.velocity).all(|v| v.is_finite())).collect();
        near.sort_by(|a, b| d2(a).total_cmp(&d2(b)));
        self.uniform.hulls = [[0.0; 4]; 3 * MAX_HULLS];
        let count = near.len().min(MAX_HULLS);
        for (i, s) in near.iter().take(MAX_HULLS).enumerate() {
            let (c, sn) = (s.angles[0].cos(), s.angles[0].sin());
            let speed = (s.velocity[0].powi(2) + s.velocity[1].powi(2)).sqrt();
            self.uniform.hulls[3 * i] = [s.position[0] as f32, s.position[1] as f32, c, sn];
            self.uniform.hulls[3 * i + 1] = [0.5 * s.size[0], 0.5 * s.size[1], s.size[2], s.position[2] as f32];
            let rate = if s.yaw_rate.is_finite() { s.yaw_rate } else { 0.0 };
            self.uniform.hulls[3 * i + 2] = [speed, 0.0, rate, 0.0];
        }
        self.uniform.misc[3] = count as f32;
        self.queue().write_buffer(&self.frame, 0, bytemuck::bytes_of(&self.uniform));
    }

    /// Replaces the interactive-wave layer by one of `options` (offscreen frames).
    pub fn set_interactive(&mut self, options: LayerOptions) -> anyhow::Result<()> {
        self.interactive = InteractiveWaves::with_options(&self.sea.gpu, options)?;
        self.band_bind = band_bind_group(&self.sea.gpu.device, &self.band_layout, &self.sea, &self.interactive);
        Ok(())
    }

    /// Throws spray from a shot's splash (eye candy: it does not enter the waves).
    pub fn add_shot_spray(&mut self, e: swell_shared::ewave::Explosion) {
        if let Some(s) = self.sprays.as_mut() {
            s.add_shot(e);
        }
    }

    /// Ships drawn.
    #[allow(dead_code)]
    pub fn ships_drawn(&self) -> usize {
        self.ships.count()
    }

    /// Advances the sea (and its foam and spray) to `t` without drawing: the offscreen
    /// frame's pre-roll.
    pub fn advance(&mut self, t: WorldTime) -> anyhow::Result<()> {
        let mut encoder = self.device().create_command_encoder(&Default::default());
        self.encode_compute(t, &mut encoder)?;
        self.queue().submit([encoder.finish()]);
        Ok(())
    }

    /// Records the cascades at `t`, the foam step and the spray step since the last call.
    fn encode_compute(&mut self, t: WorldTime, encoder: &mut wgpu::CommandEncoder) -> anyhow::Result<()> {
        // Foam steps by the time since the last frame (none on the first, at most 0.25 s).
        let foam_dt = self.last_time.map(|last| ((t.as_micros() - last.as_micros()) as f64 * 1e-6).clamp(0.0, 0.25));
        self.last_time = Some(t);
        let timer = self.timer.as_ref();
        let compute = timer.and_then(|tm| tm.span("sea compute"));
        self.sea.encode_timed(t, foam_dt, encoder, timer, compute)?;
        let time_s = t.as_micros() as f64 * 1e-6;
        // Spray runs where the plan has whitecaps, or while a shot's splash is in the air.
        let whitecaps = self.sprays_enabled;
        if let (Some(dt), Some(sprays)) =
            (foam_dt.filter(|dt| *dt > 0.0), self.sprays.as_mut().filter(|s| whitecaps || s.splashing(time_s)))
        {
            let step = SprayStep {
                time_s,
                whitecaps,
                dt: dt as f32,
                wind: self.wind,
                jacobian_max: self.sea.foam_params.threshold,
                proj: self.proj_scale,
            };
            let span = timer.and_then(|tm| tm.span("sprays"));
            let queue = self.sea.gpu.queue.clone();
            sprays.encode_step(&queue, encoder, &self.frame_bind, &self.band_bind, step, timer, span);
        }
        Ok(())
    }

    /// Evaluates the sea at `t` and draws it into `target`.
    pub fn render(&mut self, t: WorldTime, target: &wgpu::TextureView) -> anyhow::Result<()> {
        let mut encoder = self.begin_frame(t, target)?;
        self.finish_frame(&mut encoder);
        self.queue().submit([encoder.finish()]);
        self.after_submit();
        Ok(())
    }

    /// Records the sea's evaluation at `t` and its drawing into `target` into a new encoder,
    /// for the caller to add its own passes (the panel), then [`SeaRenderer::finish_frame`].
    pub fn begin_frame(&mut self, t: WorldTime, target: &wgpu::TextureView) -> anyhow::Result<wgpu::CommandEncoder> {
        let mut encoder =
            self.device().create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("frame") });
        if let Some(timer) = self.timer.as_mut() {
            timer.begin_frame();
        }
        self.encode_compute(t, &mut encoder)?;
        let iw = &self.interactive;
        let mut regions = [[0.0f32; 4]; MAX_REGIONS];
        if iw.enabled() {
            for v in iw.regions() {
                regions[v.slot] = [v.origin[0] as f32, v.origin[1] as f32, 1.0, v.weight];
            }
        }
        // The shader loops over the slots up to the last live one.
        let count = regions.iter().rposition(|r| r[2] > 0.5).map_or(0.0, |r| (r + 1) as f32);
        let o = iw.options();
        let ewave = [o.dx as f32, o.n as f32, InteractiveWaves::BORDER_CELLS as f32, count];
        self.uniform.ewave = ewave;
        self.uniform.regions = regions;
        let at = std::mem::offset_of!(FrameUniform, ewave) as u64;
        let mut bytes = bytemuck::bytes_of(&ewave).to_vec();
        bytes.extend_from_slice(bytemuck::cast_slice(&regions));
        self.queue().write_buffer(&self.frame, at, &bytes);
        let timer = self.timer.as_ref();
        {
            let timestamp_writes = timer.and_then(|tm| tm.render_writes(tm.span("sea draw")));
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("sea"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: target,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &self.depth,
                    depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Store }),
                    stencil_ops: None,
                }),
                timestamp_writes,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(0, &self.frame_bind, &[]);
            pass.set_bind_group(1, &self.band_bind, &[]);
            pass.set_pipeline(&self.sky);
            pass.draw(0..3, 0..1);
            pass.set_pipeline(&self.sea_pipeline);
            pass.draw(0..(RINGS - 1) * (SPOKES - 1) * 6, 0..1);
            self.ships.draw(&mut pass);
            let time_s = t.as_micros() as f64 * 1e-6;
            let whitecaps = self.sprays_enabled;
            if let Some(sprays) = self.sprays.as_ref().filter(|s| whitecaps || s.splashing(time_s)) {
                sprays.draw(&mut pass, &self.frame_bind);
            }
        }
        Ok(encoder)
    }

    /// Spray particles alive now (reads them back; 0 without spray).
    pub fn spray_alive(&self) -> anyhow::Result<u32> {
        self.sprays.as_ref().map_or(Ok(0), |s| s.alive(self.device(), self.queue()))
    }

    /// Spray steps run so far.
    pub fn spray_steps(&self) -> u64 {
        self.sprays.as_ref().map_or(0, |s| s.steps)
    }

    /// The pass timer, for a caller's own passes (None without timestamp queries).
    pub fn timer(&self) -> Option<&PassTimer> {
        self.timer.as_ref()
    }

    /// Ends a frame's recording: resolves its timestamps.
    pub fn finish_frame(&mut self, encoder: &mut wgpu::CommandEncoder) {
        if let Some(timer) = self.timer.as_mut() {
            timer.resolve(encoder);
        }
    }

    /// After the frame's submit: starts reading its timestamps back.
    pub fn after_submit(&self) {
        if let Some(timer) = &self.timer {
            timer.after_submit();
        }
    }

    /// GPU time per span, ms, of the newest frame read back (`wait`: wait for it), by name;
    /// empty without timestamp queries. A span no pass wrote is NaN.
    pub fn pass_times(&mut self, wait: bool) -> Vec<(&'static str, f64)> {
        let device = self.sea.gpu.device.clone();
        match self.timer.as_mut() {
            Some(t) => {
                let ms = t.poll(&device, wait).to_vec();
                t.names().iter().copied().zip(ms).collect()
            }
            None => Vec::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    use swell_shared::planner::Role;

    use super::*;

    /// The frame's sky is the sky of the sun and the weather of the moment: kept while they
    /// hold (the camera moving changes nothing), built again when the sun moves or a world
    /// edit changes the wind. The storm's is overcast, the case whose uniform integrates
    /// the hemisphere. Needs an adapter (lavapipe in CI).
    #[test]
    fn the_sky_follows_the_sun_and_the_weather() {
        let gpu = Gpu::headless().expect("a GPU adapter (install mesa-vulkan-drivers for lavapipe)");
        let scene = |text: &str, name: &str| swell_shared::scene::parse(text, name).unwrap();
        let storm = scene(include_str!("../../scenes/storm.toml"), "storm");
        let calm = scene(include_str!("../../scenes/calm_lake.toml"), "calm_lake");
        let plan = |s: &swell_shared::scene::Scene| RolePlan::full(&s.world, Role::Client).unwrap();
        let format = wgpu::TextureFormat::Rgba8UnormSrgb;
        let mut r = SeaRenderer::with_plan(gpu, &storm.world, &plan(&storm), format, (64, 36)).unwrap();
        let sky = |r: &SeaRenderer| bytemuck::bytes_of(&r.uniform.sky).to_vec();
        let want = |e: f64, t: f64, c: f64| bytemuck::bytes_of(&sky_uniform(e, t, c)).to_vec();
        let mut view = View { sun_elevation: 0.4, ..View::default() };
        r.update(&view);
        assert!(r.cloud > 0.0, "the storm is overcast");
        let overcast = want(0.4, r.turbidity, r.cloud);
        assert_eq!(sky(&r), overcast);
        view.camera[0] += 25.0;
        view.yaw += 0.5;
        r.update(&view);
        assert_eq!(sky(&r), overcast, "the camera moved");
        view.sun_elevation = 0.1;
        r.update(&view);
        assert_eq!(sky(&r), want(0.1, r.turbidity, r.cloud));
        assert_ne!(sky(&r), overcast, "the sun moved");
        let low_overcast = sky(&r);
        r.set_world(&calm.world, &plan(&calm)).unwrap();
        r.update(&view);
        assert_eq!(r.cloud, 0.0, "the calm lake's sky is clear");
        assert_eq!(sky(&r), want(0.1, r.turbidity, 0.0));
        assert_ne!(sky(&r), low_overcast, "the weather changed");
    }
}
