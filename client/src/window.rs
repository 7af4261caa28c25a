//! The window: the sea drawn every frame at the world's time, with a camera the keyboard
//! turns. `--frames N` closes it after N frames (the window test under Xvfb uses it).

use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;
use swell_shared::{WorldParams, WorldTime};
use winit::application::ApplicationHandler;
use winit::event::{ElementState, KeyEvent, WindowEvent};
use winit::event_loop::{ActiveEventLoop, EventLoop};
use winit::keyboard::{Key, NamedKey};
use winit::window::{Window, WindowId};

use std::sync::Mutex;

use crate::gpu::Gpu;
use crate::headless::Live;
use crate::render::{SeaRenderer, View};
use crate::ships::ShipDraw;

/// Interpolation delay behind the newest snapshot, us.
const INTERP_DELAY_US: i64 = 150_000;

struct Running {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    renderer: SeaRenderer,
}

struct App {
    world: WorldParams,
    clock: Box<dyn Fn() -> WorldTime>,
    live: Option<Arc<Mutex<Live>>>,
    frames_limit: Option<u64>,
    frames: u64,
    view: View,
    live_gpu: Option<Running>,
    started: Option<Instant>,
    error: Option<anyhow::Error>,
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
        let gpu = Gpu::with_surface(&instance, Some(&surface))?;
        let size = window.inner_size();
        let caps = surface.get_capabilities(&gpu_adapter_probe(&instance, &surface)?);
        let format = caps
            .formats
            .iter()
            .copied()
            .find(|f| f.is_srgb())
            .or(caps.formats.first().copied())
            .context("the surface supports no format")?;
        let config = wgpu::SurfaceConfiguration {
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            format,
            width: size.width.max(1),
            height: size.height.max(1),
            present_mode: wgpu::PresentMode::AutoVsync,
            desired_maximum_frame_latency: 2,
            alpha_mode: caps.alpha_modes[0],
            view_formats: vec![],
            color_space: wgpu::SurfaceColorSpace::default(),
        };
        let mut renderer = SeaRenderer::new(gpu, &self.world, format, (config.width, config.height))?;
        surface.configure(renderer.device(), &config);
        renderer.update(&self.view);
        eprintln!("swell-client: window {}x{} on {}", config.width, config.height, renderer.adapter());
        Ok(Running { window, surface, config, renderer })
    }

    /// World time and the ships to draw, from the session when there is one: the server's
    /// time as the clock sync serves it, ships interpolated a little behind the newest
    /// snapshot; the camera follows the player's ship.
    fn world_state(&mut self) -> (WorldTime, Vec<ShipDraw>) {
        let Some(session) = &self.live else { return ((self.clock)(), Vec::new()) };
        let s = session.lock().expect("live lock");
        let local = Live::local_now_us();
        let t = s.offset_us.map_or_else(|| (self.clock)(), |o| WorldTime::from_micros(local + o));
        let render = t.as_micros() - INTERP_DELAY_US;
        let mut ships = Vec::new();
        for &id in &s.ids {
            if let Some(st) = s.buffer.sample(id, render) {
                let own = id == s.ship;
                if own {
                    let h = f64::from(st.heading);
                    self.view.camera = [st.position[0] - 70.0 * h.cos(), st.position[1] - 70.0 * h.sin(), 22.0];
                    self.view.yaw = h;
                    self.view.pitch = -0.2;
                }
                ships.push(ShipDraw {
                    position: st.position,
                    angles: [st.heading, st.pitch, st.roll],
                    size: [32.0, 8.5, 6.4],
                    color: if own { [0.5, 0.08, 0.05] } else { [0.3, 0.2, 0.12] },
                });
            }
        }
        (t, ships)
    }

    fn frame(&mut self) -> anyhow::Result<()> {
        let (t, ships) = self.world_state();
        let view = self.view;
        let Some(live) = self.live_gpu.as_mut() else { return Ok(()) };
        if self.live.is_some() {
            live.renderer.update(&view);
            live.renderer.set_ships(&ships);
        }
        let texture = match live.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t) | wgpu::CurrentSurfaceTexture::Suboptimal(t) => t,
            other => {
                // Lost or outdated: reconfigure and try next frame.
                live.surface.configure(live.renderer.device(), &live.config);
                eprintln!("swell-client: surface {other:?}, reconfigured");
                return Ok(());
            }
        };
        live.renderer.render(t, &texture.texture.create_view(&Default::default()))?;
        live.renderer.queue().present(texture);
        self.frames += 1;
        Ok(())
    }
}

/// A second adapter request, only to read the surface's capabilities.
fn gpu_adapter_probe(instance: &wgpu::Instance, surface: &wgpu::Surface<'_>) -> anyhow::Result<wgpu::Adapter> {
    let options = wgpu::RequestAdapterOptions { compatible_surface: Some(surface), ..Default::default() };
    Ok(pollster::block_on(instance.request_adapter(&options))?)
}

impl ApplicationHandler for App {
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
        match event {
            WindowEvent::CloseRequested => el.exit(),
            WindowEvent::Resized(size) => {
                if let Some(live) = self.live_gpu.as_mut() {
                    live.config.width = size.width.max(1);
                    live.config.height = size.height.max(1);
                    live.surface.configure(live.renderer.device(), &live.config);
                    live.renderer.resize((live.config.width, live.config.height));
                    live.renderer.update(&self.view);
                }
            }
            WindowEvent::KeyboardInput {
                event: KeyEvent { logical_key, state: ElementState::Pressed, .. }, ..
            } => {
                let v = &mut self.view;
                match logical_key.as_ref() {
                    Key::Named(NamedKey::Escape) => el.exit(),
                    Key::Named(NamedKey::ArrowLeft) => v.yaw += 0.05,
                    Key::Named(NamedKey::ArrowRight) => v.yaw -= 0.05,
                    Key::Named(NamedKey::ArrowUp) => v.pitch = (v.pitch + 0.02).min(0.5),
                    Key::Named(NamedKey::ArrowDown) => v.pitch = (v.pitch - 0.02).max(-1.4),
                    Key::Character("+") => v.sun_elevation = (v.sun_elevation + 0.03).min(1.5),
                    Key::Character("-") => v.sun_elevation = (v.sun_elevation - 0.03).max(-0.1),
                    Key::Character(c) => {
                        // Helm (A/D) and sail (W/S) of the player's ship.
                        if let Some(session) = &self.live {
                            let mut s = session.lock().expect("live lock");
                            let (helm, sail) = &mut s.input;
                            match c {
                                "a" => *helm = (*helm + 0.25).min(1.0),
                                "d" => *helm = (*helm - 0.25).max(-1.0),
                                "w" => *sail = (*sail + 0.25).min(1.0),
                                "s" => *sail = (*sail - 0.25).max(0.0),
                                _ => {}
                            }
                        }
                    }
                    _ => {}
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

/// Opens the window and draws `world`'s sea until closed (or for `frames` frames): at the
/// session's server time and with its ships when `live` is given, else at `clock()`'s time.
/// Returns the frames drawn and the mean frame time.
pub fn run(
    world: WorldParams,
    clock: Box<dyn Fn() -> WorldTime>,
    live: Option<Arc<Mutex<Live>>>,
    frames: Option<u64>,
) -> anyhow::Result<(u64, f64)> {
    let event_loop = EventLoop::new().context("no display (set DISPLAY, or run under xvfb-run)")?;
    let mut app = App {
        world,
        clock,
        live,
        frames_limit: frames,
        frames: 0,
        view: View::default(),
        live_gpu: None,
        started: None,
        error: None,
    };
    event_loop.run_app(&mut app)?;
    if let Some(e) = app.error {
        return Err(e);
    }
    let secs = app.started.map_or(0.0, |s| s.elapsed().as_secs_f64());
    Ok((app.frames, if app.frames > 0 { secs * 1e3 / app.frames as f64 } else { 0.0 }))
}
