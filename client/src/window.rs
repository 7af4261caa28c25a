//! The window: the sea drawn every frame at the world's time, the ships where the server
//! puts them, and the tuning panel. `--frames N` closes it after N frames, and
//! `--save-frame FILE` writes the last of them as presented (the window test under Xvfb uses
//! both).
//!
//! Keys: A/D helm, W/S sail, Space fires at the point the camera looks at, C cycles the
//! cameras (follow, orbit, chase, free), arrows turn the orbit and free cameras, I/K, J/L and
//! U/O move the free camera (forward/back, left/right, down/up), +/- move the sun, F1 shows or
//! hides the panel, Escape quits.
//!
//! The window thread owns its session ([`Client`]: the sans-IO session and the handle of
//! its network driver, which runs on a thread of its own). It pumps the session every frame
//! and at its timeouts between frames, reads it in one place, [`read_session`], once a frame,
//! and hands it the player's helm and sail, shots and world edits as [`Command`]s.

use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;
use swell_shared::{WorldParams, WorldTime};
use winit::application::ApplicationHandler;
use winit::event::{ElementState, KeyEvent, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::{Key, NamedKey};
use winit::window::{Window, WindowId};

use swell_shared::net::protocol::ClientMessage;
use swell_shared::planner::{self, ClientView, RolePlan};
use swell_shared::scene::Scene;

use crate::camera::{place_camera, Camera, FREE_SPEED_MPS};
use crate::gpu::Gpu;
use crate::interactive::ShipTrack;
use crate::net::Client;
use crate::panel::{Diagnostics, Panel, PanelGpu};
use crate::render::{SeaRenderer, View};
use crate::session::{Command, End, Event, LocalTime, Session};
use crate::ships::ShipDraw;

/// Frames in a row whose surface is lost or outdated before the client gives the display up.
const MAX_SURFACE_FAILURES: u32 = 10;

/// The display went away (the window closed by the system, the X server gone): the client
/// ends cleanly with this reason rather than panicking.
#[derive(Debug)]
struct DisplayLost(String);

impl std::fmt::Display for DisplayLost {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "display lost: {}", self.0)
    }
}

impl std::error::Error for DisplayLost {}

/// Configures the window's surface again; false when that fails (wgpu reports a surface it
/// cannot configure by panicking, which is caught here: the display is gone).
fn reconfigure(running: &Running) -> bool {
    if running.config.width == 0 || running.config.height == 0 {
        return true;
    }
    let (surface, device, config) = (&running.surface, running.renderer.device(), &running.config);
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| surface.configure(device, config))).is_ok()
}

/// How far behind the synced server time the window shows ships, us.
pub const INTERP_DELAY_US: i64 = 150_000;

/// Block coefficient assumed for the window's ships' wakes (the session knows the hulls'
/// sizes and drafts, not their classes' block coefficients): the shipped classes' middle.
const WINDOW_BLOCK_COEFFICIENT: f64 = 0.5;

struct Running {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    renderer: SeaRenderer,
    panel: PanelGpu,
}

struct App {
    world: WorldParams,
    /// The session with the server, owned by this thread; its driver runs on another.
    client: Client,
    frames_limit: Option<u64>,
    /// Where to write the last frame of `frames_limit`, copied from the surface texture.
    save_frame: Option<std::path::PathBuf>,
    frames: u64,
    view: View,
    live_gpu: Option<Running>,
    started: Option<Instant>,
    error: Option<anyhow::Error>,
    camera: Camera,
    /// Orbit yaw and pitch relative to the ship, rad (the chase camera looks around by the yaw).
    orbit: (f64, f64),
    /// The free camera's held movement keys: forward, right, up (-1, 0 or 1 each).
    free_move: [f64; 3],
    /// The world version the renderer draws.
    world_version: u64,
    panel: Panel,
    diag: Diagnostics,
    last_frame: Option<Instant>,
    /// Frames in a row whose surface was lost or outdated.
    surface_failures: u32,
    /// Helm and sail of the player's ship, as last handed to the session.
    steer: (f32, f32),
}

/// One frame's view of the session: everything the window reads from it, taken by
/// [`read_session`].
#[derive(Debug, Default)]
struct SessionFrame {
    /// Server time as the clock sync serves it (None before the first pong).
    time: Option<WorldTime>,
    /// The ships, interpolated [`INTERP_DELAY_US`] behind, and which is the player's.
    ships: Vec<ShipDraw>,
    own: Option<usize>,
    /// The tracks at each step time the interactive layer asked for (s).
    tracks: Vec<(f64, Vec<ShipTrack>)>,
    /// Explosions heard since the last frame.
    explosions: Vec<swell_shared::net::protocol::Event>,
    /// A world the renderer does not draw yet, and its version.
    world: Option<(WorldParams, u64)>,
    world_edits: bool,
    offset_ms: Option<f64>,
    rtt_ms: Option<f64>,
    /// The session ended (the window goes on drawing the sea without ships).
    ended: Option<End>,
}

/// Reads one frame of the session at local time `now`: its events (explosions heard, its
/// end), the server time, the ships (the player's with the sail `own_sail`), the tracks at
/// `step_times(time)` for the interactive waves, a new world if its version is not `version`.
fn read_session(
    s: &mut Session,
    now: LocalTime,
    version: u64,
    own_sail: f32,
    step_times: impl Fn(WorldTime) -> Vec<f64>,
) -> SessionFrame {
    let (mut explosions, mut ended) = (Vec::new(), None);
    while let Some(ev) = s.poll_event() {
        match ev {
            Event::Explosion(e) => explosions.push(e.to_event()),
            Event::Ended(end) => ended = Some(end),
            _ => {}
        }
    }
    let server_us = s.server_time(now);
    let time = server_us.map(WorldTime::from_micros);
    let delay = s.interp_delay_us();
    let own_id = s.own_ship();
    // The player's own ship is drawn where it is predicted to be now (the helm answers at
    // once); the others as they were, the interpolation delay behind.
    let own_now = s.own_predicted(now);
    let s = &*s;
    let ship_at = |id: u32, render_us: i64| -> Option<ShipDraw> {
        let st = match own_now {
            Some(p) if Some(id) == own_id => p,
            _ => s.ship_at(id, render_us)?,
        };
        let hull = s.hull(id);
        let size = [hull.length_m, hull.beam_m, hull.depth_m];
        let velocity = [st.velocity[0], st.velocity[1]];
        // Rate of turn over the last half second, for the wake's turning circle.
        let before = s.ship_at(id, render_us - 500_000);
        let yaw_rate = before.map_or(0.0, |b| {
            let d = (st.heading - b.heading + std::f32::consts::PI).rem_euclid(std::f32::consts::TAU)
                - std::f32::consts::PI;
            d / 0.5
        });
        Some(ShipDraw {
            position: st.position,
            angles: [st.heading, st.pitch, st.roll],
            size,
            color: crate::ships::paint_for_length(size[0]),
            velocity,
            sail: if Some(id) == own_id { own_sail } else { crate::ships::sail_from_speed(size[0], velocity) },
            yaw_rate,
        })
    };
    let (mut ships, mut own) = (Vec::new(), None);
    if let Some(t) = time {
        for &id in s.ships() {
            if let Some(d) = ship_at(id, t.as_micros() - delay) {
                if Some(id) == own_id {
                    own = Some(ships.len());
                }
                ships.push(d);
            }
        }
    }
    // Every ship's track as it is drawn (interpolated the same delay behind).
    let track_at = |time: f64| -> Vec<ShipTrack> {
        let render = (time * 1e6).round() as i64 - delay;
        s.ships()
            .iter()
            .filter_map(|&id| {
                let st = s.ship_at(id, render)?;
                let hull = s.hull(id);
                let velocity = [f64::from(st.velocity[0]), f64::from(st.velocity[1])];
                let speed = velocity[0].hypot(velocity[1]);
                Some(ShipTrack {
                    id,
                    position: [st.position[0], st.position[1]],
                    velocity,
                    heading: f64::from(st.heading),
                    size: [f64::from(hull.length_m), f64::from(hull.beam_m)],
                    head_m: crate::wake::pressure_head(WINDOW_BLOCK_COEFFICIENT, f64::from(hull.draft_m), speed),
                })
            })
            .collect()
    };
    let tracks = time.map_or_else(Vec::new, |t| step_times(t).into_iter().map(|k| (k, track_at(k))).collect());
    let world = (s.world_version() != version).then(|| s.world().cloned().map(|w| (w, s.world_version()))).flatten();
    SessionFrame {
        time,
        ships,
        own,
        tracks,
        explosions,
        world,
        world_edits: s.world_edits(),
        offset_ms: server_us.map(|t| (t - now.as_micros()) as f64 / 1e3),
        rtt_ms: s.rtt_us().map(|r| r as f64 / 1e3),
        ended,
    }
}

impl App {
    fn open(&mut self, el: &ActiveEventLoop) -> anyhow::Result<Running> {
        let window = Arc::new(el.create_window(
            Window::default_attributes().with_title("Swell").with_inner_size(winit::dpi::LogicalSize::new(1280, 720)),
        )?);
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_with_display_handle_from_env(Box::new(
            el.owned_display_handle(),
        )));
        let surface = instance.create_surface(window.clone())?;
        let gpu = Gpu::new(instance, Some(&surface))?;
        let size = window.inner_size();
        let caps = surface.get_capabilities(&gpu.adapter);
        let format = caps
            .formats
            .iter()
            .copied()
            .find(|f| f.is_srgb())
            .or(caps.formats.first().copied())
            .context("the surface supports no format")?;
        let mut usage = wgpu::TextureUsages::RENDER_ATTACHMENT;
        if self.save_frame.is_some() {
            // The frame is copied from the surface texture itself: what is presented.
            anyhow::ensure!(
                caps.usages.contains(wgpu::TextureUsages::COPY_SRC),
                "--save-frame: this surface's textures cannot be copied from (usages {:?})",
                caps.usages
            );
            anyhow::ensure!(
                surface_rgba(format).is_some(),
                "--save-frame: the surface's format {format:?} is not 8-bit RGBA or BGRA"
            );
            usage |= wgpu::TextureUsages::COPY_SRC;
        }
        let config = wgpu::SurfaceConfiguration {
            usage,
            format,
            width: size.width.max(1),
            height: size.height.max(1),
            present_mode: wgpu::PresentMode::AutoVsync,
            desired_maximum_frame_latency: 2,
            alpha_mode: caps.alpha_modes[0],
            view_formats: vec![],
            color_space: wgpu::SurfaceColorSpace::default(),
        };
        let plan = client_plan(&self.world, &self.view, config.height)?;
        let mut renderer = SeaRenderer::with_plan(gpu, &self.world, &plan, format, (config.width, config.height))?;
        surface.configure(renderer.device(), &config);
        renderer.update(&self.view);
        eprintln!("swell-client: window {}x{} on {}", config.width, config.height, renderer.adapter());
        self.diag.adapter = renderer.adapter().to_string();
        let panel = PanelGpu::new(&window, renderer.device(), format);
        Ok(Running { window, surface, config, renderer, panel })
    }

    /// Pumps the session and takes its frame, puts the camera on the player's ship, and steps
    /// the interactive waves with the session's explosions and tracks.
    fn sync(&mut self) -> anyhow::Result<(WorldTime, Vec<ShipDraw>, bool)> {
        let now = self.client.pump();
        let layer = self.live_gpu.as_ref().map(|r| &r.renderer.interactive);
        let frame = read_session(&mut self.client.session, now, self.world_version, self.steer.1, |t| {
            layer.map_or_else(Vec::new, |l| l.step_times(t))
        });
        if let Some(end) = &frame.ended {
            tracing::warn!("session ended: {end}");
            eprintln!("swell-client: session ended: {end}");
        }
        self.diag.clock_offset_ms = frame.offset_ms;
        self.diag.rtt_ms = frame.rtt_ms;
        self.diag.ships = frame.ships.len();
        self.diag.warnings = crate::logs::init().lines();
        // A world the server changed (this panel's edit or another client's): new cascades.
        if let Some((world, version)) = frame.world {
            if let Some(running) = self.live_gpu.as_mut() {
                let plan = client_plan(&world, &self.view, running.config.height)?;
                running.renderer.set_world(&world, &plan)?;
            }
            self.world = world;
            self.world_version = version;
        }
        // Before the first pong the session has no server time: the sea waits at the epoch.
        let t = frame.time.unwrap_or(WorldTime::ZERO);
        if let Some(own) = frame.own.map(|i| &frame.ships[i]) {
            place_camera(self.camera, &mut self.view, own, self.orbit);
        }
        if let Some(running) = self.live_gpu.as_mut() {
            // The planner's rule, live: eWave runs once there is a source (a ship or a shot).
            let sources = !frame.ships.is_empty() || !frame.explosions.is_empty();
            for ev in &frame.explosions {
                if let Err(e) = running.renderer.interactive.add_event(ev) {
                    tracing::warn!("explosion ignored: {e:#}");
                }
                if let swell_shared::net::protocol::Event::Explosion { time_us, position, radius_m, energy_j, .. } = *ev
                {
                    running.renderer.add_shot_spray(swell_shared::ewave::Explosion {
                        position,
                        time: time_us as f64 * 1e-6,
                        radius: f64::from(radius_m),
                        energy: f64::from(energy_j),
                    });
                }
            }
            let iw = &mut running.renderer.interactive;
            if sources || iw.enabled() {
                let tracks = &frame.tracks;
                let at = |time: f64| -> Vec<ShipTrack> {
                    tracks.iter().find(|(k, _)| (k - time).abs() < 1e-9).map_or_else(Vec::new, |(_, v)| v.clone())
                };
                iw.advance(t, [self.view.camera[0], self.view.camera[1]], at)?;
            }
        }
        Ok((t, frame.ships, frame.world_edits))
    }

    /// Moves the free camera by the held keys over `dt` seconds.
    fn fly(&mut self, dt: f64) {
        if self.camera != Camera::Free {
            return;
        }
        let v = &mut self.view;
        let [f, r, u] = self.free_move;
        let (c, s) = (v.yaw.cos(), v.yaw.sin());
        let step = FREE_SPEED_MPS * dt.clamp(0.0, 0.25);
        v.camera[0] += step * (f * c + r * s);
        v.camera[1] += step * (f * s - r * c);
        v.camera[2] = (v.camera[2] + step * u).max(0.5);
    }

    fn frame(&mut self) -> anyhow::Result<()> {
        let now = Instant::now();
        if let Some(last) = self.last_frame.replace(now) {
            let ms = now.duration_since(last).as_secs_f64() * 1e3;
            self.diag.frame_ms = if self.diag.frame_ms > 0.0 { 0.9 * self.diag.frame_ms + 0.1 * ms } else { ms };
            self.fly(ms * 1e-3);
        }
        let (t, ships, edits) = self.sync()?;
        let Some(running) = self.live_gpu.as_mut() else { return Ok(()) };
        self.diag.passes = running.renderer.pass_times(false).into_iter().filter(|(_, ms)| ms.is_finite()).collect();
        let texture = match running.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t) | wgpu::CurrentSurfaceTexture::Suboptimal(t) => {
                self.surface_failures = 0;
                t
            }
            wgpu::CurrentSurfaceTexture::Timeout | wgpu::CurrentSurfaceTexture::Occluded => return Ok(()),
            other => {
                // Outdated or lost: reconfigure and try next frame; a surface that stays lost
                // (the display is gone) ends the client cleanly.
                self.surface_failures += 1;
                tracing::warn!("surface {other:?} ({} in a row), reconfiguring", self.surface_failures);
                anyhow::ensure!(
                    self.surface_failures <= MAX_SURFACE_FAILURES && reconfigure(running),
                    DisplayLost(format!("the window's surface is {other:?} and cannot be configured again"))
                );
                return Ok(());
            }
        };
        let target = texture.texture.create_view(&Default::default());
        // The panel runs first: its sun and exposure apply to this frame.
        let mut view = self.view;
        let mut request = None;
        let (panel, diag, world, version) = (&mut self.panel, &self.diag, &self.world, self.world_version);
        let ui_frame = running.panel.run(&running.window, |ctx: &egui::Context| {
            request = panel.ui(ctx, world, version, edits, &mut view, diag);
        });
        running.renderer.set_ships(&ships);
        running.renderer.update(&view);
        let mut encoder = running.renderer.begin_frame(t, &target)?;
        let writes = running.renderer.timer().and_then(|tm| tm.render_writes(tm.span("ui")));
        let (device, queue) = (running.renderer.device().clone(), running.renderer.queue().clone());
        running.panel.paint(ui_frame, &running.window, &device, &queue, &mut encoder, &target, writes);
        running.renderer.finish_frame(&mut encoder);
        // The last frame of `--frames`, copied out in the same submission, before present.
        let save = self.save_frame.as_ref().filter(|_| self.frames_limit == Some(self.frames + 1));
        let readback = save.map(|path| {
            (path, crate::gpu::TextureReadback::record(&device, &mut encoder, &texture.texture, "saved frame"))
        });
        queue.submit([encoder.finish()]);
        running.renderer.after_submit();
        queue.present(texture);
        if let Some((path, readback)) = readback {
            let bgra = !surface_rgba(running.config.format).expect("checked at open");
            let rgba = readback.rgba(&device, bgra)?;
            let (w, h) = readback.size();
            crate::offscreen::write_png(path, &rgba, (w, h))
                .with_context(|| format!("--save-frame: writing {}", path.display()))?;
            eprintln!("swell-client: frame {} ({w}x{h}) saved to {}", self.frames + 1, path.display());
        }
        // Sun and exposure from the panel; the camera itself follows the ship.
        self.view.sun_elevation = view.sun_elevation;
        self.view.sun_azimuth = view.sun_azimuth;
        self.view.exposure = view.exposure;
        if let Some(ClientMessage::EditWorld { world_toml }) = request {
            self.client.command(Command::EditWorld { world_toml });
        }
        self.frames += 1;
        Ok(())
    }

    /// Fires at the point of the sea the camera looks at (or 200 m ahead, looking up).
    fn fire(&mut self) {
        let v = &self.view;
        let dir = [v.yaw.cos() * v.pitch.cos(), v.yaw.sin() * v.pitch.cos(), v.pitch.sin()];
        let dist = if dir[2] < -0.02 { (v.camera[2] / -dir[2]).min(500.0) } else { 200.0 };
        let h = (dir[0] * dir[0] + dir[1] * dir[1]).sqrt().max(1e-9);
        let target = [v.camera[0] + dir[0] / h * dist * h, v.camera[1] + dir[1] / h * dist * h];
        self.client.command(Command::Fire { target });
    }
}

/// Whether an 8-bit surface format is RGBA (true) or BGRA (false); None for any other.
fn surface_rgba(format: wgpu::TextureFormat) -> Option<bool> {
    use wgpu::TextureFormat as F;
    match format {
        F::Rgba8Unorm | F::Rgba8UnormSrgb => Some(true),
        F::Bgra8Unorm | F::Bgra8UnormSrgb => Some(false),
        _ => None,
    }
}

/// The planner's client plan for a session's world seen from `view` in a window `height_px`
/// tall: its bands and sizes, foam and spray. The session knows the world, not the scene's
/// ships: eWave follows the planner's rule at run time instead (a ship or a shot is a source).
fn client_plan(world: &WorldParams, view: &View, height_px: u32) -> anyhow::Result<RolePlan> {
    let scene = Scene {
        name: "session".into(),
        description: String::new(),
        world: world.clone(),
        ship_classes: Vec::new(),
        ships: Vec::new(),
        interactive: Default::default(),
        server: Default::default(),
    };
    let v = ClientView { eye_height_m: view.camera[2], pitch_rad: view.pitch, fov_y_rad: view.fov_y, height_px };
    Ok(planner::plan_scene(&scene, &v)?.client)
}

impl ApplicationHandler for App {
    /// The session's clock pings and inputs go on between frames too: the loop wakes for
    /// its next timeout.
    fn about_to_wait(&mut self, el: &ActiveEventLoop) {
        self.client.pump();
        if let Some(wait) = self.client.until_timeout() {
            el.set_control_flow(ControlFlow::WaitUntil(Instant::now() + wait));
        }
    }

    fn resumed(&mut self, el: &ActiveEventLoop) {
        if self.live_gpu.is_some() {
            return;
        }
        match self.open(el) {
            Ok(running) => {
                running.window.request_redraw();
                self.live_gpu = Some(running);
                self.started = Some(Instant::now());
            }
            Err(e) => {
                self.error = Some(e);
                el.exit();
            }
        }
    }

    fn window_event(&mut self, el: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        if let Some(running) = self.live_gpu.as_mut() {
            let used = running.panel.on_event(&running.window, &event);
            let keyboard = matches!(event, WindowEvent::KeyboardInput { .. });
            if used && (!keyboard || running.panel.wants_keyboard()) {
                return;
            }
        }
        match event {
            WindowEvent::CloseRequested => el.exit(),
            WindowEvent::Resized(size) => {
                if let Some(live) = self.live_gpu.as_mut() {
                    live.config.width = size.width.max(1);
                    live.config.height = size.height.max(1);
                    if !reconfigure(live) {
                        self.error = Some(DisplayLost("the window cannot be resized".into()).into());
                        el.exit();
                        return;
                    }
                    live.renderer.resize((live.config.width, live.config.height));
                    live.renderer.update(&self.view);
                }
            }
            WindowEvent::KeyboardInput { event: KeyEvent { logical_key, state, repeat, .. }, .. } => {
                let pressed = state == ElementState::Pressed;
                // The free camera moves while its keys are held.
                let held = if pressed { 1.0 } else { 0.0 };
                match logical_key.as_ref() {
                    Key::Character("i") => self.free_move[0] = held,
                    Key::Character("k") => self.free_move[0] = -held,
                    Key::Character("l") => self.free_move[1] = held,
                    Key::Character("j") => self.free_move[1] = -held,
                    Key::Character("o") => self.free_move[2] = held,
                    Key::Character("u") => self.free_move[2] = -held,
                    _ => {}
                }
                if !pressed {
                    return;
                }
                let free = self.camera == Camera::Free;
                let v = &mut self.view;
                let (helm, sail) = self.steer;
                match logical_key.as_ref() {
                    Key::Named(NamedKey::Escape) => el.exit(),
                    Key::Named(NamedKey::ArrowLeft) if free => v.yaw += 0.05,
                    Key::Named(NamedKey::ArrowRight) if free => v.yaw -= 0.05,
                    Key::Named(NamedKey::ArrowUp) if free => v.pitch = (v.pitch + 0.03).min(1.4),
                    Key::Named(NamedKey::ArrowDown) if free => v.pitch = (v.pitch - 0.03).max(-1.4),
                    Key::Named(NamedKey::ArrowLeft) => self.orbit.0 += 0.05,
                    Key::Named(NamedKey::ArrowRight) => self.orbit.0 -= 0.05,
                    Key::Named(NamedKey::ArrowUp) => self.orbit.1 = (self.orbit.1 + 0.02).min(-0.02),
                    Key::Named(NamedKey::ArrowDown) => self.orbit.1 = (self.orbit.1 - 0.02).max(-1.4),
                    Key::Named(NamedKey::F1) => self.panel.open = !self.panel.open,
                    Key::Named(NamedKey::Space) if !repeat => self.fire(),
                    Key::Character("c") if !repeat => {
                        self.camera = self.camera.next();
                        self.orbit.0 = 0.0;
                        tracing::info!("camera: {:?}", self.camera);
                    }
                    Key::Character("+") => v.sun_elevation = (v.sun_elevation + 0.03).min(1.5),
                    Key::Character("-") => v.sun_elevation = (v.sun_elevation - 0.03).max(-0.1),
                    // Helm (A/D) and sail (W/S) of the player's ship.
                    Key::Character("a") => self.steer = ((helm + 0.25).min(1.0), sail),
                    Key::Character("d") => self.steer = ((helm - 0.25).max(-1.0), sail),
                    Key::Character("w") => self.steer = (helm, (sail + 0.25).min(1.0)),
                    Key::Character("s") => self.steer = (helm, (sail - 0.25).max(0.0)),
                    _ => {}
                }
                if self.steer != (helm, sail) {
                    let (helm, sail) = self.steer;
                    self.client.command(Command::Steer { helm, sail });
                }
                if let Some(live) = self.live_gpu.as_mut() {
                    live.renderer.update(&self.view);
                }
            }
            WindowEvent::RedrawRequested => {
                if let Err(e) = self.frame() {
                    self.error = Some(e);
                    el.exit();
                    return;
                }
                if self.frames_limit.is_some_and(|n| self.frames >= n) {
                    el.exit();
                } else if let Some(live) = &self.live_gpu {
                    live.window.request_redraw();
                }
            }
            _ => {}
        }
    }
}

/// Opens the window and draws `world`'s sea until closed (or for `frames` frames), at the
/// session's server time and with its ships; quits the session at the end. With `frames`
/// and `save_frame`, the last frame is written there as a PNG (copied from the surface
/// texture before it is presented; an error where the surface cannot be copied from).
/// Returns the frames drawn and the mean frame time.
pub fn run(
    world: WorldParams,
    client: Client,
    frames: Option<u64>,
    save_frame: Option<std::path::PathBuf>,
) -> anyhow::Result<(u64, f64)> {
    let event_loop = EventLoop::new().context("no display (set DISPLAY, or run under xvfb-run)")?;
    let world_version = client.session.world_version();
    let mut app = App {
        world,
        client,
        frames_limit: frames,
        save_frame,
        frames: 0,
        view: View::default(),
        live_gpu: None,
        started: None,
        error: None,
        camera: Camera::Follow,
        orbit: (0.0, -0.25),
        free_move: [0.0; 3],
        world_version,
        panel: Panel::default(),
        diag: Diagnostics::default(),
        last_frame: None,
        surface_failures: 0,
        steer: (0.0, 0.0),
    };
    let looped = event_loop.run_app(&mut app);
    let App { client, error, started, frames, live_gpu, .. } = app;
    let secs = started.map_or(0.0, |s| s.elapsed().as_secs_f64());
    drop(live_gpu);
    client.finish();
    if let Err(e) = looped {
        // The event loop itself failed (the X server went away mid-run): end cleanly.
        tracing::warn!("window event loop ended: {e}");
        eprintln!("swell-client: display lost: {e}");
        return Ok((frames, 0.0));
    }
    if let Some(e) = error {
        if e.downcast_ref::<DisplayLost>().is_some() {
            eprintln!("swell-client: {e}");
        } else {
            return Err(e);
        }
    }
    Ok((frames, if frames > 0 { secs * 1e3 / frames as f64 } else { 0.0 }))
}
