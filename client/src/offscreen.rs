//! Offscreen frames: `swell-client --offscreen --scene S --time T --width W --height H --out F.png
//! [--bench-frames N --json]` renders one frame without a window, deterministically for the
//! given parameters and time, and optionally times further frames.

use std::path::PathBuf;

use anyhow::Context;
use swell_shared::{scene, WorldParams, WorldTime};

use swell_shared::planner::{self, ClientView, Role, RolePlan};

use crate::gpu::{Gpu, GpuCounters};
use crate::interactive::ShipTrack;
use crate::render::{SeaRenderer, View};
use crate::ships::ShipDraw;

/// What `--offscreen` was given.
#[derive(Debug)]
pub struct OffscreenArgs {
    /// Scene file.
    pub scene: PathBuf,
    /// Output PNG.
    pub out: PathBuf,
    /// World time, s.
    pub time: f64,
    /// Width and height, pixels.
    pub size: (u32, u32),
    /// Sun elevation, degrees.
    pub sun_elevation_deg: f64,
    /// Frames to time after the first.
    pub bench_frames: Option<u32>,
    /// One JSON object on stdout.
    pub json: bool,
    /// Render everything instead of the scene's client plan (`swell_shared::planner`).
    pub full: bool,
}

/// Renders the frame `args` describe and writes it.
pub fn run(args: OffscreenArgs) -> anyhow::Result<()> {
    let OffscreenArgs { scene, out, time, size, sun_elevation_deg, bench_frames, json, full } = args;
    anyhow::ensure!(
        (1..=8192).contains(&size.0) && (1..=8192).contains(&size.1),
        "--width and --height must be 1 to 8192, not {}x{}",
        size.0,
        size.1
    );
    anyhow::ensure!(
        sun_elevation_deg.is_finite() && sun_elevation_deg.abs() <= 90.0,
        "--sun-elevation-deg must be within [-90, 90], not {sun_elevation_deg}"
    );
    let scene = scene::load(&scene)?;
    let t = WorldTime::from_secs_f64(time).with_context(|| format!("--time must be finite, not {time}"))?;
    let view = View { sun_elevation: sun_elevation_deg.to_radians(), ..Default::default() };
    // The scene's ships where they start, level at their equilibrium draft.
    let ships: Vec<ShipDraw> = scene
        .ships
        .iter()
        .filter_map(|s| {
            let c = scene.class_of(s)?;
            Some(ShipDraw {
                position: [s.x_m, s.y_m, -c.equilibrium_draft()],
                angles: [s.heading_rad as f32, 0.0, 0.0],
                size: [c.length_m as f32, c.beam_m as f32, c.hull_depth() as f32],
                color: [0.3, 0.2, 0.12],
            })
        })
        .collect();
    // Their wakes: each ship has sailed its heading at `OFFSCREEN_SPEED_PER_SAIL` (m/s) x its sail
    // setting to where it starts at `t`; the interactive grid follows the first ship.
    let tracks: Vec<ShipTrack> = scene
        .ships
        .iter()
        .filter_map(|s| {
            let c = scene.class_of(s)?;
            let speed = OFFSCREEN_SPEED_PER_SAIL * s.sail.clamp(0.0, 1.0);
            Some(ShipTrack {
                position: [s.x_m, s.y_m],
                velocity: [speed * s.heading_rad.cos(), speed * s.heading_rad.sin()],
                heading: s.heading_rad,
                size: [c.length_m, c.beam_m],
                head_m: ShipTrack::head_for(c),
            })
        })
        .collect();
    let plan = if full {
        RolePlan::full(&scene.world, Role::Client)?
    } else {
        let v = ClientView {
            eye_height_m: view.camera[2],
            pitch_rad: view.pitch,
            fov_y_rad: view.fov_y,
            height_px: size.1,
        };
        planner::plan_scene(&scene, &v)?.client
    };
    let frame =
        render_offscreen(Gpu::new()?, &scene.world, &plan, &ships, &tracks, t, &view, size, bench_frames.unwrap_or(0))?;
    let (adapter, frame_ms) = (&frame.adapter, frame.frame_ms);
    write_png(&out, &frame.rgba, size)?;
    eprintln!("swell-client: {} ({}x{}) on {adapter}", out.display(), size.0, size.1);
    if let Some(n) = bench_frames {
        // Per-pass GPU times where the adapter has timestamp queries; null where it has not.
        let passes = frame
            .pass_ms
            .as_ref()
            .map(|p| p.iter().map(|(k, v)| (k.to_string(), serde_json::json!(v))).collect::<serde_json::Map<_, _>>());
        let v = serde_json::json!({
            "adapter": adapter, "width": size.0, "height": size.1, "frames": n, "frame_ms": frame_ms,
            "gpu_pass_ms": passes, "timestamp_queries": frame.pass_ms.is_some(),
            "spray_particles": frame.spray_particles, "full": full, "bands": plan.bands, "foam": plan.foam,
            "spray": plan.spray, "ewave": plan.ewave,
            "roughness_bands": plan.roughness_bands().iter().map(|b| b.0).collect::<Vec<_>>(),
            // Everything the command ran: the 3 s foam pre-roll, the frame, the bench frames.
            "counters": frame.counters,
        });
        if json {
            println!("{v}");
        } else {
            println!(
                "{n} frames at {}x{}: {:.2} ms a frame on {adapter}",
                size.0,
                size.1,
                frame_ms.unwrap_or(f64::NAN)
            );
        }
    }
    Ok(())
}

/// Speed of a scene's ship per unit of sail in offscreen frames, m/s (no server sails them).
const OFFSCREEN_SPEED_PER_SAIL: f64 = 12.0;

/// Seconds of interactive waves before an offscreen frame: long enough for a wake to form
/// behind a ship and for the start-up ring to leave the grid.
const WAKE_SPIN_UP_S: f64 = 6.0;

/// An offscreen frame and what timing it measured.
#[derive(Debug)]
pub struct OffscreenFrame {
    /// RGBA8 (sRGB) rows, top to bottom.
    pub rgba: Vec<u8>,
    /// The adapter's description.
    pub adapter: String,
    /// Mean wall time of the bench frames, ms.
    pub frame_ms: Option<f64>,
    /// Mean GPU time per timed span over the bench frames, ms (None without timestamp
    /// queries or bench frames).
    pub pass_ms: Option<Vec<(&'static str, f64)>>,
    /// Spray particles alive in the frame.
    pub spray_particles: u32,
    /// The GPU work recorded over the whole command.
    pub counters: GpuCounters,
}

/// Renders one frame of `plan` offscreen; then, when `bench_frames > 0`, renders that many more frames
/// (each a sea evaluation and a draw, waited for) and measures their mean wall time and,
/// where timestamp queries exist, their mean GPU time per pass.
///
/// `tracks` are the ships at `t`, moving at constant velocity: the interactive waves run over
/// [`WAKE_SPIN_UP_S`] before `t` along those straight tracks, centred on the first track.
#[allow(clippy::too_many_arguments)]
pub fn render_offscreen(
    gpu: Gpu,
    world: &WorldParams,
    plan: &RolePlan,
    ships: &[ShipDraw],
    tracks: &[ShipTrack],
    t: WorldTime,
    view: &View,
    (w, h): (u32, u32),
    bench_frames: u32,
) -> anyhow::Result<OffscreenFrame> {
    let format = wgpu::TextureFormat::Rgba8UnormSrgb;
    let mut r = SeaRenderer::with_plan(gpu, world, plan, format, (w, h))?;
    r.update(view);
    r.set_ships(ships);
    // Foam has memory: grow it over the 3 s before the frame (or since the epoch, when
    // nearer), in fixed steps, so the frame is the same every time.
    for k in (1..=30).rev() {
        let tk = t.add_secs(-0.1 * f64::from(k));
        if tk.as_micros() < 0 {
            continue;
        }
        r.advance(tk)?;
    }
    let t0 = t.as_micros() as f64 * 1e-6;
    let at = |time: f64| -> Vec<ShipTrack> {
        let dt = time - t0;
        tracks
            .iter()
            .map(|s| ShipTrack {
                position: [s.position[0] + s.velocity[0] * dt, s.position[1] + s.velocity[1] * dt],
                ..*s
            })
            .collect()
    };
    let centre = |time: f64| at(time).first().map_or([view.camera[0], view.camera[1]], |s| s.position);
    // Wakes only where the plan runs eWave (a scene with ships or explosions).
    if plan.ewave {
        r.interactive.advance(t.add_secs(-WAKE_SPIN_UP_S), centre, at)?;
        r.interactive.advance(t, centre, at)?;
    }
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
    let spray_particles = r.spray_alive()?;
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
    let (mut frame_ms, mut pass_ms) = (None, None);
    if bench_frames > 0 {
        let target = texture.create_view(&Default::default());
        let mut sums: Vec<(&'static str, f64, u32)> = Vec::new();
        let started = std::time::Instant::now();
        for i in 0..bench_frames {
            r.render(t.add_secs(f64::from(i + 1) / 60.0), &target)?;
            r.device().poll(wgpu::PollType::wait_indefinitely())?;
            for (name, ms) in r.pass_times(true) {
                if ms.is_finite() {
                    match sums.iter_mut().find(|s| s.0 == name) {
                        Some(s) => (s.1, s.2) = (s.1 + ms, s.2 + 1),
                        None => sums.push((name, ms, 1)),
                    }
                }
            }
        }
        frame_ms = Some(started.elapsed().as_secs_f64() * 1e3 / f64::from(bench_frames));
        if r.timer().is_some() {
            pass_ms = Some(sums.into_iter().map(|(n, s, c)| (n, s / f64::from(c))).collect());
        }
    }
    let mut counters = r.counters();
    counters.spray_passes = r.spray_steps();
    counters.ewave_steps = r.interactive.steps();
    Ok(OffscreenFrame { rgba, adapter: r.adapter().to_string(), frame_ms, pass_ms, spray_particles, counters })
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
