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

use crate::gpu::Gpu;
use crate::render::{SeaRenderer, View};

struct Live {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    renderer: SeaRenderer,
}

struct App {
    world: WorldParams,
    clock: Box<dyn Fn() -> WorldTime>,
    frames_limit: Option<u64>,
    frames: u64,
    view: View,
    live: Option<Live>,
    started: Option<Instant>,
    error: Option<anyhow::Error>,
}

impl App {
    fn open(&mut self, el: &ActiveEventLoop) -> anyhow::Result<Live> {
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
        Ok(Live { window, surface, config, renderer })
    }

    fn frame(&mut self) -> anyhow::Result<()> {
        let t = (self.clock)();
        let Some(live) = self.live.as_mut() else { return Ok(()) };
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
        if self.live.is_some() {
            return;
        }
        match self.open(el) {
            Ok(live) => {
                live.window.request_redraw();
                self.live = Some(live);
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
                if let Some(live) = self.live.as_mut() {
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
                    _ => {}
                }
                if let Some(live) = self.live.as_mut() {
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
                } else if let Some(live) = &self.live {
                    live.window.request_redraw();
                }
            }
            _ => {}
        }
    }
}

/// Opens the window and draws `world`'s sea at `clock()`'s time until closed (or for
/// `frames` frames). Returns the frames drawn and the mean frame time.
pub fn run(world: WorldParams, clock: Box<dyn Fn() -> WorldTime>, frames: Option<u64>) -> anyhow::Result<(u64, f64)> {
    let event_loop = EventLoop::new().context("no display (set DISPLAY, or run under xvfb-run)")?;
    let mut app = App {
        world,
        clock,
        frames_limit: frames,
        frames: 0,
        view: View::default(),
        live: None,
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
