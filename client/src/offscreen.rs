//! Offscreen frames: `swell-client --offscreen --scene S --time T --width W --height H --out F.png
//! [--bench-frames N --json]` renders one frame without a window, deterministically for the
//! given parameters and time, and optionally times further frames.

use std::path::PathBuf;

use anyhow::Context;
use swell_shared::{scene, WorldParams, WorldTime};

use swell_shared::planner::{self, ClientView, Role, RolePlan};

use crate::gpu::{Gpu, GpuCounters};
use crate::interactive::{LayerOptions, ShipTrack};
use crate::render::{SeaRenderer, View};
use crate::ships::ShipDraw;
use swell_shared::ewave::Explosion;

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
    /// Seconds of wakes before the frame ([`WAKE_SPIN_UP_S`] by default).
    pub wake_spin_up_s: f64,
    /// Foam and spray steps before the frame ([`FOAM_PRE_ROLL`] by default).
    pub foam_pre_roll: u32,
    /// One JSON object on stdout.
    pub json: bool,
    /// Render everything instead of the scene's client plan (`swell_shared::planner`).
    pub full: bool,
    /// Sun azimuth, degrees from +x (east) toward +y (north).
    pub sun_azimuth_deg: f64,
    /// Camera position, m (default: the default view's).
    pub camera: Option<[f64; 3]>,
    /// Point the camera looks at, m (default: the default view's direction).
    pub look_at: Option<[f64; 3]>,
    /// Shots: `(x, y, seconds before the frame)`, each an explosion of a cannon ball.
    pub shots: Vec<[f64; 3]>,
    /// The chase camera on the deck of this ship (index in the scene), looking this many
    /// degrees to port of its bow.
    pub chase: Option<(usize, f64)>,
}

/// Renders the frame `args` describe and writes it.
pub fn run(args: OffscreenArgs) -> anyhow::Result<()> {
    let OffscreenArgs {
        scene,
        out,
        time,
        size,
        sun_elevation_deg,
        bench_frames,
        wake_spin_up_s,
        foam_pre_roll,
        json,
        full,
        sun_azimuth_deg,
        camera,
        look_at,
        shots,
        chase,
    } = args;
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
    anyhow::ensure!(sun_azimuth_deg.is_finite(), "--sun-azimuth-deg must be finite, not {sun_azimuth_deg}");
    anyhow::ensure!(
        wake_spin_up_s.is_finite() && (0.0..=120.0).contains(&wake_spin_up_s),
        "--wake-spin-up-s must be 0 to 120 s, not {wake_spin_up_s}"
    );
    anyhow::ensure!(foam_pre_roll <= 240, "--foam-pre-roll must be 0 to 240 steps, not {foam_pre_roll}");
    let mut view = View {
        sun_elevation: sun_elevation_deg.to_radians(),
        sun_azimuth: sun_azimuth_deg.to_radians(),
        ..Default::default()
    };
    if let Some(c) = camera {
        anyhow::ensure!(c.iter().all(|v| v.is_finite()), "--camera must be three finite numbers, not {c:?}");
        view.camera = c;
    }
    if let Some(target) = look_at {
        anyhow::ensure!(
            target.iter().all(|v| v.is_finite()) && target != view.camera,
            "--look-at must be three finite numbers away from the camera, not {target:?}"
        );
        view = view.looking_at(view.camera, target);
    }
    let (ships, tracks) = scene_ships(&scene, t)?;
    if let Some((i, yaw_deg)) = chase {
        anyhow::ensure!(i < ships.len(), "--chase {i}: the scene has {} ships", ships.len());
        anyhow::ensure!(yaw_deg.is_finite(), "--look-yaw-deg must be finite, not {yaw_deg}");
        crate::camera::place_camera(crate::camera::Camera::Chase, &mut view, &ships[i], (yaw_deg.to_radians(), 0.0));
    }
    for s in &shots {
        anyhow::ensure!(
            s.iter().all(|v| v.is_finite()) && s[2] >= 0.0,
            "--shot must be X,Y,AGE with a finite point and an age >= 0 s, not {s:?}"
        );
    }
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
    let t_s = t.as_micros() as f64 * 1e-6;
    let explosions: Vec<Explosion> = shots
        .iter()
        .map(|s| Explosion { position: [s[0], s[1]], time: t_s - s[2], radius: SHOT_RADIUS_M, energy: SHOT_ENERGY_J })
        .collect();
    let scene_view =
        SceneView { ships: &ships, tracks: &tracks, explosions: &explosions, wake_spin_up_s, foam_pre_roll };
    let frame =
        render_offscreen(Gpu::headless()?, &scene.world, &plan, scene_view, t, &view, size, bench_frames.unwrap_or(0))?;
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
            // Everything the command ran: the foam pre-roll (12 steps of 0.25 s by default), the
            // wake spin-up, the frame, the bench frames.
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

/// The scene's ships at `t` as a server would have them: each at its spawn point, sailing its
/// spawn heading at the steady speed of the server's sailing model for its sail setting in the
/// local wind (`SailParams::target_speed`, the first spectrum's wind), and posed on the sea at
/// `t` by the server's buoyancy (`target_pose`: the plane fit of its hull samples on the CPU
/// sea), so a storm's ships pitch and roll on its waves. Their tracks (for the wakes) are the
/// straight lines that reach those points at `t`, each with its head from its size and speed
/// ([`crate::wake`]).
fn scene_ships(scene: &scene::Scene, t: WorldTime) -> anyhow::Result<(Vec<ShipDraw>, Vec<ShipTrack>)> {
    let sea = swell_shared::SeaState::at(scene.world.clone(), t)?;
    let wind = scene.world.spectra.first().map_or((0.0, 0.0), |w| (w.wind_speed_mps, w.wind_dir_rad));
    let sailing = swell_shared::buoyancy::SailParams::default();
    let (mut ships, mut tracks) = (Vec::new(), Vec::new());
    for (i, s) in scene.ships.iter().enumerate() {
        let Some(c) = scene.class_of(s) else { continue };
        let sail = s.sail.clamp(0.0, 1.0);
        let speed = sailing.target_speed(sail, wind.0, wind.1 + std::f64::consts::PI, s.heading_rad);
        let velocity = [speed * s.heading_rad.cos(), speed * s.heading_rad.sin()];
        let pose = swell_shared::buoyancy::target_pose(c, s.x_m, s.y_m, s.heading_rad, &sea, None).pose;
        ships.push(ShipDraw {
            position: pose.position,
            angles: [pose.heading as f32, pose.pitch as f32, pose.roll as f32],
            size: [c.length_m as f32, c.beam_m as f32, c.hull_depth() as f32],
            color: crate::ships::paint(&c.name),
            velocity: velocity.map(|v| v as f32),
            sail: sail as f32,
            yaw_rate: 0.0,
        });
        tracks.push(ShipTrack {
            id: i as u32,
            position: [s.x_m, s.y_m],
            velocity,
            heading: s.heading_rad,
            size: [c.length_m, c.beam_m],
            head_m: crate::wake::pressure_head(c.block_coefficient, c.equilibrium_draft(), speed),
        });
    }
    Ok((ships, tracks))
}

/// Seconds of interactive waves before an offscreen frame by default: long enough for a wake
/// of a few ship lengths to form behind a ship (tests that are not about wakes ask for less:
/// each second is two eWave steps per region).
pub const WAKE_SPIN_UP_S: f64 = 12.0;

/// The offscreen frame's interactive waves: the window's grid in 0.5 s steps (the window's
/// are 0.1 s; the tracks here are straight, which eWave integrates exactly over any step), and
/// no schedule: one solver per region from the spin-up on (no other client has to match it).
const OFFSCREEN_EWAVE: LayerOptions =
    LayerOptions { dt: 0.5, period_s: None, max_steps_per_advance: None, ..LayerOptions::WINDOW };

/// Foam and spray steps before an offscreen frame by default, and their length, s: 3 s of
/// memory in the renderer's longest foam step (it clamps a frame's step to 0.25 s).
pub const FOAM_PRE_ROLL: (u32, f64) = (12, 0.25);

/// A shot's crater radius, m, and wave energy, J: the splash the server announces
/// (`swell_server::core::requests::SHOT_SPLASH`), so an offscreen shot is the window's.
pub const SHOT_RADIUS_M: f64 = swell_server::core::requests::SHOT_SPLASH.0 as f64;
/// See [`SHOT_RADIUS_M`].
pub const SHOT_ENERGY_J: f64 = swell_server::core::requests::SHOT_SPLASH.1 as f64;

/// What an offscreen frame shows besides the sea.
#[derive(Debug, Clone, Copy)]
pub struct SceneView<'a> {
    /// The ships to draw.
    pub ships: &'a [ShipDraw],
    /// Their tracks at the frame's time (straight, constant velocity), for the wakes.
    pub tracks: &'a [ShipTrack],
    /// Explosions (world time), for rings and spray.
    pub explosions: &'a [Explosion],
    /// Seconds of wakes along the tracks before the frame.
    pub wake_spin_up_s: f64,
    /// Foam and spray steps of [`FOAM_PRE_ROLL`]'s length before the frame.
    pub foam_pre_roll: u32,
}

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
/// `wake_spin_up_s` before `t` along those straight tracks, centred on the first track.
#[allow(clippy::too_many_arguments)]
pub fn render_offscreen(
    gpu: Gpu,
    world: &WorldParams,
    plan: &RolePlan,
    scene_view: SceneView<'_>,
    t: WorldTime,
    view: &View,
    (w, h): (u32, u32),
    bench_frames: u32,
) -> anyhow::Result<OffscreenFrame> {
    let format = wgpu::TextureFormat::Rgba8UnormSrgb;
    let SceneView { ships, tracks, explosions, wake_spin_up_s, foam_pre_roll } = scene_view;
    let mut r = SeaRenderer::with_plan(gpu, world, plan, format, (w, h))?;
    r.set_interactive(OFFSCREEN_EWAVE.for_world(world))?;
    r.update(view);
    r.set_ships(ships);
    for (i, e) in explosions.iter().enumerate() {
        r.interactive.add_explosion(i as u64, *e)?;
        r.add_shot_spray(*e);
    }
    // Foam has memory: grow it over the steps before the frame (3 s by default, or since the
    // epoch, when nearer), in fixed steps, so the frame is the same every time.
    let (steps, step_s) = (foam_pre_roll, FOAM_PRE_ROLL.1);
    for k in (1..=steps).rev() {
        let tk = t.add_secs(-step_s * f64::from(k));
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
    let camera = [view.camera[0], view.camera[1]];
    // Wakes only where the plan runs eWave (a scene with ships or explosions) or shots fall.
    if plan.ewave || !explosions.is_empty() {
        r.interactive.advance(t.add_secs(-wake_spin_up_s), camera, at)?;
        r.interactive.advance(t, camera, at)?;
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
    let mut encoder = r.device().create_command_encoder(&Default::default());
    let readback = crate::gpu::TextureReadback::record(r.device(), &mut encoder, &texture, "offscreen readback");
    r.queue().submit([encoder.finish()]);
    let rgba = readback.rgba(r.device(), false)?;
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
///
/// The frame is opaque, so the file is RGB (a quarter smaller), with the encoder's best
/// compression and adaptive row filters.
pub fn write_png(path: &std::path::Path, rgba: &[u8], (w, h): (u32, u32)) -> anyhow::Result<()> {
    let file = std::io::BufWriter::new(std::fs::File::create(path)?);
    let mut enc = png::Encoder::new(file, w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Best);
    enc.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
    let rgb: Vec<u8> = rgba.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect();
    enc.write_header()?.write_image_data(&rgb)?;
    Ok(())
}
