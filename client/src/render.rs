//! The sea renderer: the GPU cascades drawn with the talk's lighting, into any texture view
//! (a window's surface or an offscreen image), in the manner of wgpu's examples
//! (`new`, `resize`, `update`, `render`).

use bytemuck::{Pod, Zeroable};
use glam::{Mat4, Vec3};
use swell_shared::{WorldParams, WorldTime};
use wgpu::util::DeviceExt;

use swell_shared::planner::{Role, RolePlan};

use crate::gpu::{Gpu, GpuCounters, GpuSea};

/// The render shader's source (validated by naga in `cargo test`).
pub const SEA_RENDER_WGSL: &str = include_str!("../../shaders/sea_render.wgsl");
/// The ship shader's source.
pub const SHIPS_WGSL: &str = include_str!("../../shaders/ships.wgsl");

/// A ship to draw: its pose (the keel point under the waterplane centre, and the angles
/// of `swell_shared::buoyancy::Pose`) and its hull's size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShipDraw {
    /// Keel position, m.
    pub position: [f64; 3],
    /// Heading, pitch (bow up), roll (starboard down), rad.
    pub angles: [f32; 3],
    /// Length, beam and hull depth, m.
    pub size: [f32; 3],
    /// Linear RGB.
    pub color: [f32; 3],
}

/// Most ships drawn in one frame.
pub const MAX_SHIPS: usize = 256;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct ShipInstance {
    model: [[f32; 4]; 4],
    color: [f32; 4],
}

/// A hull: a box with a pointed bow, x forward in [-0.5, 0.5], y in [-0.5, 0.5], keel at z = 0,
/// deck at z = 1, as triangles of (position, normal).
fn hull_mesh() -> Vec<[f32; 6]> {
    let p = |x: f32, y: f32, z: f32| [x, y, z];
    // Deck and keel outlines: stern corners, shoulders, bow point.
    let outline = [p(-0.5, -0.5, 0.0), p(0.25, -0.5, 0.0), p(0.5, 0.0, 0.0), p(0.25, 0.5, 0.0), p(-0.5, 0.5, 0.0)];
    let keel_scale = 0.6; // the bottom is narrower than the deck
    let mut tris = Vec::new();
    let mut push = |a: [f32; 3], b: [f32; 3], c: [f32; 3]| {
        let u = Vec3::from(b) - Vec3::from(a);
        let v = Vec3::from(c) - Vec3::from(a);
        let n = u.cross(v).normalize_or_zero();
        for q in [a, b, c] {
            tris.push([q[0], q[1], q[2], n.x, n.y, n.z]);
        }
    };
    let deck = |q: [f32; 3]| [q[0], q[1], 1.0];
    let keel = |q: [f32; 3]| [q[0], q[1] * keel_scale, 0.0];
    for i in 0..outline.len() {
        let (a, b) = (outline[i], outline[(i + 1) % outline.len()]);
        push(keel(a), keel(b), deck(b));
        push(keel(a), deck(b), deck(a));
    }
    for i in 1..outline.len() - 1 {
        push(deck(outline[0]), deck(outline[i + 1]), deck(outline[i]));
        push(keel(outline[0]), keel(outline[i]), keel(outline[i + 1]));
    }
    tris
}

/// Where the camera is and where the sun is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// Camera position, m (z up).
    pub camera: [f64; 3],
    /// Heading of the view, rad from +x.
    pub yaw: f64,
    /// Pitch of the view, rad (negative looks down).
    pub pitch: f64,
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
            fov_y: 50f64.to_radians(),
            sun_elevation: 25f64.to_radians(),
            sun_azimuth: 0.6,
            exposure: 1.4,
        }
    }
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct BandUniform {
    geom: [f32; 4],
    slope_var: [f32; 4],
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct FrameUniform {
    view_proj: [[f32; 4]; 4],
    camera: [f32; 4],
    sun_dir: [f32; 4],
    grid: [f32; 4],
    scatter_k: [f32; 4],
    scatter_color: [f32; 4],
    foam_color: [f32; 4],
    misc: [f32; 4],
    bands: [BandUniform; 4],
}

const RINGS: u32 = 256;
const SPOKES: u32 = 256;
/// Depth format of the renderer.
pub const DEPTH: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// Draws a world's sea.
pub struct SeaRenderer {
    sea: GpuSea,
    frame: wgpu::Buffer,
    inv_view_proj: wgpu::Buffer,
    frame_bind: wgpu::BindGroup,
    band_bind: wgpu::BindGroup,
    sky: wgpu::RenderPipeline,
    sea_pipeline: wgpu::RenderPipeline,
    ship_pipeline: wgpu::RenderPipeline,
    hull: wgpu::Buffer,
    hull_vertices: u32,
    instances: wgpu::Buffer,
    ship_count: u32,
    depth: wgpu::TextureView,
    size: (u32, u32),
    uniform: FrameUniform,
    last_time: std::cell::Cell<Option<WorldTime>>,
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

impl SeaRenderer {
    /// A renderer of `world`'s sea into targets of `format` and `size`: every band, foam on.
    pub fn new(gpu: Gpu, world: &WorldParams, format: wgpu::TextureFormat, size: (u32, u32)) -> anyhow::Result<Self> {
        Self::with_plan(gpu, world, &RolePlan::full(world, Role::Client)?, format, size)
    }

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
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("sea_render"),
            source: wgpu::ShaderSource::Wgsl(SEA_RENDER_WGSL.into()),
        });
        let uniform_entry = |binding, visibility| wgpu::BindGroupLayoutEntry {
            binding,
            visibility,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let vf = wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT;
        let frame_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("frame"),
            entries: &[uniform_entry(0, vf), uniform_entry(1, vf)],
        });
        let band_entries: Vec<_> = (0..8)
            .map(|b| wgpu::BindGroupLayoutEntry {
                binding: b,
                visibility: vf,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Storage { read_only: true },
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            })
            .collect();
        let band_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("bands"),
            entries: &band_entries,
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("render"),
            bind_group_layouts: &[Some(&frame_layout), Some(&band_layout)],
            immediate_size: 0,
        });
        let frame = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("frame"),
            size: std::mem::size_of::<FrameUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let inv_view_proj = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("inv_view_proj"),
            size: 64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let frame_bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("frame"),
            layout: &frame_layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: frame.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: inv_view_proj.as_entire_binding() },
            ],
        });
        // Bands beyond the world's count bind band 0's buffer and are disabled in the uniform.
        let band_bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("bands"),
            layout: &band_layout,
            entries: &(0..8)
                .map(|i| {
                    // Bindings 0-3: each band's fields; 4-7: its foam energy.
                    let b = &sea.bands[(i % 4).min(sea.bands.len() - 1)];
                    let buffer = if i < 4 { &b.fields } else { &b.foam };
                    wgpu::BindGroupEntry { binding: i as u32, resource: buffer.as_entire_binding() }
                })
                .collect::<Vec<_>>(),
        });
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
        let ship_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("ships"),
            source: wgpu::ShaderSource::Wgsl(SHIPS_WGSL.into()),
        });
        let ship_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("ships"),
            bind_group_layouts: &[Some(&frame_layout)],
            immediate_size: 0,
        });
        let ship_pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("ships"),
            layout: Some(&ship_layout),
            vertex: wgpu::VertexState {
                module: &ship_module,
                entry_point: Some("vs_ship"),
                compilation_options: Default::default(),
                buffers: &[
                    Some(wgpu::VertexBufferLayout { array_stride: 24, step_mode: wgpu::VertexStepMode::Vertex, attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3] }),
                    Some(wgpu::VertexBufferLayout {
                        array_stride: std::mem::size_of::<ShipInstance>() as u64,
                        step_mode: wgpu::VertexStepMode::Instance,
                        attributes: &wgpu::vertex_attr_array![2 => Float32x4, 3 => Float32x4, 4 => Float32x4, 5 => Float32x4, 6 => Float32x4],
                    }),
                ],
            },
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState { module: &ship_module, entry_point: Some("fs_ship"), compilation_options: Default::default(), targets: &[Some(format.into())] }),
            multiview_mask: None,
            cache: None,
        });
        let mesh = hull_mesh();
        let hull = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("hull"),
            contents: bytemuck::cast_slice(&mesh),
            usage: wgpu::BufferUsages::VERTEX,
        });
        let instances = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("ships"),
            size: (MAX_SHIPS * std::mem::size_of::<ShipInstance>()) as u64,
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let depth = depth_view(device, size);
        let mut uniform = FrameUniform::zeroed();
        for (i, b) in sea.bands.iter().enumerate() {
            uniform.bands[i] = BandUniform {
                geom: [b.spec.patch_m as f32, b.spec.n as f32, 30.0 * b.spec.patch_m as f32, 1.0],
                slope_var: [b.slope_var[0], b.slope_var[1], b.slope_var[2], 0.0],
            };
        }
        // Roughness-only bands: disabled slots (no fields) that keep their slope moments.
        for (slot, (_, m)) in (sea.bands.len()..4).zip(plan.roughness_bands()) {
            uniform.bands[slot].slope_var = [m[0] as f32, m[1] as f32, m[2] as f32, 0.0];
        }
        Ok(SeaRenderer {
            sea,
            frame,
            inv_view_proj,
            frame_bind,
            band_bind,
            sky,
            sea_pipeline,
            ship_pipeline,
            hull,
            hull_vertices: mesh.len() as u32,
            instances,
            ship_count: 0,
            depth,
            size,
            uniform,
            last_time: std::cell::Cell::new(None),
        })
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
        let view_m = Mat4::look_to_rh(eye, dir, Vec3::Z);
        let proj = Mat4::perspective_rh(view.fov_y as f32, aspect as f32, 0.2, 40_000.0);
        let vp = proj * view_m;
        let half_h = ((view.fov_y / 2.0).tan() * aspect).atan();
        let sun = [
            (view.sun_azimuth.cos() * view.sun_elevation.cos()) as f32,
            (view.sun_azimuth.sin() * view.sun_elevation.cos()) as f32,
            view.sun_elevation.sin() as f32,
        ];
        let u = &mut self.uniform;
        u.view_proj = vp.to_cols_array_2d();
        u.camera = [eye.x, eye.y, eye.z, (view.fov_y / h) as f32];
        u.sun_dir = [sun[0], sun[1], sun[2], 3.0 * (sun[2].max(0.0) * 4.0).min(1.0)];
        u.grid = [view.yaw as f32, (half_h + 0.35).min(std::f64::consts::PI) as f32, 0.5, 20_000.0];
        u.scatter_k = [1.5, 0.18, 0.03, 0.4];
        u.scatter_color = [0.02, 0.12, 0.13, 0.0];
        u.foam_color = [0.85, 0.88, 0.9, 0.25];
        u.misc = [RINGS as f32, SPOKES as f32, view.exposure as f32, 0.0];
        self.queue().write_buffer(&self.frame, 0, bytemuck::bytes_of(&self.uniform));
        self.queue().write_buffer(&self.inv_view_proj, 0, bytemuck::cast_slice(&vp.inverse().to_cols_array()));
    }

    /// Sets the ships to draw (at most [`MAX_SHIPS`]).
    pub fn set_ships(&mut self, ships: &[ShipDraw]) {
        let data: Vec<ShipInstance> = ships
            .iter()
            .take(MAX_SHIPS)
            .map(|s| {
                let [heading, pitch, roll] = s.angles;
                let p = Vec3::new(s.position[0] as f32, s.position[1] as f32, s.position[2] as f32);
                let model = Mat4::from_translation(p)
                    * Mat4::from_rotation_z(heading)
                    * Mat4::from_rotation_y(-pitch)
                    * Mat4::from_rotation_x(roll)
                    * Mat4::from_scale(Vec3::from(s.size));
                ShipInstance { model: model.to_cols_array_2d(), color: [s.color[0], s.color[1], s.color[2], 1.0] }
            })
            .collect();
        self.queue().write_buffer(&self.instances, 0, bytemuck::cast_slice(&data));
        self.ship_count = data.len() as u32;
    }

    /// Evaluates the sea at `t` and draws it into `target`.
    pub fn render(&self, t: WorldTime, target: &wgpu::TextureView) -> anyhow::Result<()> {
        let mut encoder =
            self.device().create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("frame") });
        // Foam steps by the time since the last frame (none on the first, at most 0.25 s).
        let foam_dt =
            self.last_time.get().map(|last| ((t.as_micros() - last.as_micros()) as f64 * 1e-6).clamp(0.0, 0.25));
        self.last_time.set(Some(t));
        self.sea.encode(t, foam_dt, &mut encoder)?;
        {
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
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_bind_group(0, &self.frame_bind, &[]);
            pass.set_bind_group(1, &self.band_bind, &[]);
            pass.set_pipeline(&self.sky);
            pass.draw(0..3, 0..1);
            pass.set_pipeline(&self.sea_pipeline);
            pass.draw(0..(RINGS - 1) * (SPOKES - 1) * 6, 0..1);
            if self.ship_count > 0 {
                pass.set_pipeline(&self.ship_pipeline);
                pass.set_vertex_buffer(0, self.hull.slice(..));
                pass.set_vertex_buffer(1, self.instances.slice(..));
                pass.draw(0..self.hull_vertices, 0..self.ship_count);
            }
        }
        self.queue().submit([encoder.finish()]);
        Ok(())
    }
}

/// Renders one frame of `plan` offscreen and returns it as RGBA8 (sRGB) rows, top to bottom,
/// with the adapter's name; then, when `bench_frames > 0`, renders that many more frames (each
/// a sea evaluation and a draw, waited for) and returns their mean wall time in ms; and the
/// GPU work recorded over the whole command.
#[allow(clippy::too_many_arguments)]
pub fn render_offscreen(
    gpu: Gpu,
    world: &WorldParams,
    plan: &RolePlan,
    ships: &[ShipDraw],
    t: WorldTime,
    view: &View,
    (w, h): (u32, u32),
    bench_frames: u32,
) -> anyhow::Result<(Vec<u8>, String, Option<f64>, GpuCounters)> {
    let format = wgpu::TextureFormat::Rgba8UnormSrgb;
    let mut r = SeaRenderer::with_plan(gpu, world, plan, format, (w, h))?;
    r.update(view);
    r.set_ships(ships);
    // Foam has memory: grow it over the 3 s before the frame, in fixed steps, so the frame
    // is the same every time.
    for k in (1..=30).rev() {
        let mut encoder = r.device().create_command_encoder(&Default::default());
        r.sea.encode(t.add_secs(-0.1 * f64::from(k)), Some(0.1), &mut encoder)?;
        r.queue().submit([encoder.finish()]);
    }
    r.last_time.set(Some(t.add_secs(-0.1)));
    let texture = r.device().create_texture(&wgpu::TextureDescriptor {
        label: Some("offscreen"),
        size: wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        view_formats: &[],
    });
    r.render(t, &texture.create_view(&Default::default()))?;
    let row = (w * 4).div_ceil(256) * 256;
    let buffer = r.device().create_buffer(&wgpu::BufferDescriptor {
        label: Some("offscreen readback"),
        size: (row * h) as u64,
        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
        mapped_at_creation: false,
    });
    let mut encoder = r.device().create_command_encoder(&Default::default());
    encoder.copy_texture_to_buffer(
        texture.as_image_copy(),
        wgpu::TexelCopyBufferInfo {
            buffer: &buffer,
            layout: wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(row), rows_per_image: Some(h) },
        },
        wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
    );
    r.queue().submit([encoder.finish()]);
    let data: Vec<u8> = crate::gpu::read_mapped(r.device(), &buffer)?;
    let mut rgba = Vec::with_capacity((w * h * 4) as usize);
    for y in 0..h as usize {
        rgba.extend_from_slice(&data[y * row as usize..y * row as usize + (w * 4) as usize]);
    }
    let mut frame_ms = None;
    if bench_frames > 0 {
        let target = texture.create_view(&Default::default());
        let started = std::time::Instant::now();
        for i in 0..bench_frames {
            r.render(t.add_secs(f64::from(i + 1) / 60.0), &target)?;
            r.device().poll(wgpu::PollType::wait_indefinitely())?;
        }
        frame_ms = Some(started.elapsed().as_secs_f64() * 1e3 / f64::from(bench_frames));
    }
    Ok((rgba, r.adapter().to_string(), frame_ms, r.counters()))
}

/// Writes RGBA8 pixels as a PNG.
pub fn write_png(path: &std::path::Path, rgba: &[u8], (w, h): (u32, u32)) -> anyhow::Result<()> {
    let file = std::io::BufWriter::new(std::fs::File::create(path)?);
    let mut enc = png::Encoder::new(file, w, h);
    enc.set_color(png::ColorType::Rgba);
    enc.set_depth(png::BitDepth::Eight);
    enc.write_header()?.write_image_data(rgba)?;
    Ok(())
}
