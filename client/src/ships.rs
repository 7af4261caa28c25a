//! Ships drawn from the poses the network delivers: one hull mesh, instanced per ship,
//! scaled to each ship's class and lit like the sea (`shaders/ships.wgsl`).

use bytemuck::{Pod, Zeroable};
use glam::{Mat4, Vec3};
use wgpu::util::DeviceExt;

/// The ship shader's source (validated by naga in `cargo test`).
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

/// The ship layer of a renderer: its pipeline, the hull mesh and the instance buffer.
pub(crate) struct ShipLayer {
    pipeline: wgpu::RenderPipeline,
    hull: wgpu::Buffer,
    hull_vertices: u32,
    instances: wgpu::Buffer,
    count: u32,
}

impl std::fmt::Debug for ShipLayer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ShipLayer").field("count", &self.count).finish()
    }
}

impl ShipLayer {
    /// A layer drawing into `format` with `depth`, reading the frame uniform through
    /// `frame_layout` (group 0).
    pub(crate) fn new(
        device: &wgpu::Device,
        frame_layout: &wgpu::BindGroupLayout,
        format: wgpu::TextureFormat,
        depth: wgpu::TextureFormat,
    ) -> Self {
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("ships"),
            source: wgpu::ShaderSource::Wgsl(SHIPS_WGSL.into()),
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("ships"),
            bind_group_layouts: &[Some(frame_layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("ships"),
            layout: Some(&layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_ship"),
                compilation_options: Default::default(),
                buffers: &[
                    Some(wgpu::VertexBufferLayout {
                        array_stride: 24,
                        step_mode: wgpu::VertexStepMode::Vertex,
                        attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3],
                    }),
                    Some(wgpu::VertexBufferLayout {
                        array_stride: std::mem::size_of::<ShipInstance>() as u64,
                        step_mode: wgpu::VertexStepMode::Instance,
                        attributes: &wgpu::vertex_attr_array![2 => Float32x4, 3 => Float32x4, 4 => Float32x4, 5 => Float32x4, 6 => Float32x4],
                    }),
                ],
            },
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: Some(wgpu::DepthStencilState {
                format: depth,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs_ship"),
                compilation_options: Default::default(),
                targets: &[Some(format.into())],
            }),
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
        ShipLayer { pipeline, hull, hull_vertices: mesh.len() as u32, instances, count: 0 }
    }

    /// Sets the ships to draw (at most [`MAX_SHIPS`]).
    pub(crate) fn set(&mut self, queue: &wgpu::Queue, ships: &[ShipDraw]) {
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
        queue.write_buffer(&self.instances, 0, bytemuck::cast_slice(&data));
        self.count = data.len() as u32;
    }

    /// Draws the ships into `pass` (whose group 0 is the frame uniform).
    pub(crate) fn draw(&self, pass: &mut wgpu::RenderPass<'_>) {
        if self.count > 0 {
            pass.set_pipeline(&self.pipeline);
            pass.set_vertex_buffer(0, self.hull.slice(..));
            pass.set_vertex_buffer(1, self.instances.slice(..));
            pass.draw(0..self.hull_vertices, 0..self.count);
        }
    }
}
