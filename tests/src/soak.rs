//! `swell-report soak --minutes M`: a real `swell-server` process and players who join, sail,
//! fire and leave at random (most with a goodbye, some by dropping the connection
//! mid-game), for `M` minutes. It reports
//! the server's resident memory over time, the tick's mean and lateness (99th percentile of
//! the server's per-second windows), and whether ships are conserved: once every player is
//! gone and the scene's grace (a soak scene keeps a departed player's ship for 3 s) has run
//! out, the world holds exactly the scene's ships again.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::Context;
use serde_json::{json, Value};
use swell_server::{frame, tls};
use swell_shared::net::codec;
use swell_shared::net::protocol::{ClientHello, ClientMessage, Fire, Input, ServerMessage, PROTOCOL_VERSION};

use crate::server_proc::{beside, rss_kb, ServerProc};

/// How the soak runs.
#[derive(clap::Args, Debug, Clone)]
pub struct SoakArgs {
    /// Minutes of players coming and going.
    #[arg(long, default_value_t = 1.0)]
    pub minutes: f64,
    /// Players at once.
    #[arg(long, default_value_t = 12)]
    pub players: usize,
    /// The scene (its `[server]` rule is replaced by a 3 s grace).
    #[arg(long, default_value = "scenes/open_ocean.toml")]
    pub scene: PathBuf,
    /// The swell-server binary (default: the one beside this binary).
    #[arg(long)]
    pub server: Option<PathBuf>,
    /// Seed of the players' choices.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

const GRACE_S: f64 = 3.0;
/// How long after the last player the world is looked at: the grace and a margin.
const SETTLE_S: f64 = GRACE_S + 3.0;

/// A small deterministic generator for the players' choices (splitmix64).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[derive(Default)]
struct Counts {
    joined: AtomicU64,
    refused: AtomicU64,
    vanished: AtomicU64,
    shots: AtomicU64,
    snapshots: AtomicU64,
}

/// One player slot: join, sail and fire for a while, leave; again until `end`.
async fn player(
    slot: usize,
    addr: SocketAddr,
    cert: Vec<u8>,
    end: Instant,
    seed: u64,
    counts: Arc<Counts>,
) -> anyhow::Result<()> {
    let mut rng = Rng(seed ^ (slot as u64).wrapping_mul(0x2545_f491_4f6c_dd1d));
    // Each slot plays from its own loopback address, as players do from their own.
    let from = IpAddr::V4(Ipv4Addr::new(127, 1, (slot / 250) as u8, (slot % 250) as u8 + 1));
    let endpoint = quinn::Endpoint::client(SocketAddr::new(from, 0))?;
    let config = tls::client_config(cert.into())?;
    while Instant::now() < end {
        let Ok(Ok(conn)) =
            tokio::time::timeout(Duration::from_secs(5), endpoint.connect_with(config.clone(), addr, "localhost")?)
                .await
        else {
            counts.refused.fetch_add(1, Ordering::Relaxed);
            tokio::time::sleep(Duration::from_millis(200)).await;
            continue;
        };
        let (mut send, mut recv) = conn.open_bi().await?;
        let hello =
            ClientHello { protocol_version: PROTOCOL_VERSION, client_name: format!("soak-{slot}"), resume_token: None };
        frame::write(&mut send, &ClientMessage::Hello(hello)).await?;
        let welcome = match frame::read::<ServerMessage>(&mut recv).await {
            Ok(Some(ServerMessage::Welcome(w))) => w,
            _ => {
                counts.refused.fetch_add(1, Ordering::Relaxed);
                tokio::time::sleep(Duration::from_millis(200)).await;
                continue;
            }
        };
        counts.joined.fetch_add(1, Ordering::Relaxed);
        // Keep reading the stream and the datagrams, as a client does.
        let reader =
            tokio::spawn(async move { while let Ok(Some(_)) = frame::read::<ServerMessage>(&mut recv).await {} });
        let c = conn.clone();
        let snaps = counts.clone();
        let datagrams = tokio::spawn(async move {
            while c.read_datagram().await.is_ok() {
                snaps.snapshots.fetch_add(1, Ordering::Relaxed);
            }
        });
        let stay = Duration::from_secs_f64(1.0 + 14.0 * rng.uniform());
        let left = Instant::now() + stay;
        let (helm, sail) = (rng.uniform() * 2.0 - 1.0, rng.uniform());
        let mut seq = 0u32;
        let mut tick = tokio::time::interval(Duration::from_millis(100));
        let mut position = [0.0f64; 2];
        while Instant::now() < left.min(end) {
            tick.tick().await;
            seq += 1;
            let input = ClientMessage::Input(Input { seq, helm: helm as f32, sail: sail as f32, ack: None });
            let _ = conn.send_datagram(codec::encode(&input)?.into());
            if rng.uniform() < 0.1 {
                // A shot somewhere around: in range or not, the server judges.
                let a = rng.uniform() * std::f64::consts::TAU;
                position = [position[0] + 200.0 * a.cos(), position[1] + 200.0 * a.sin()];
                let fire = ClientMessage::Fire(Fire { seq, target: position });
                if frame::write(&mut send, &fire).await.is_ok() {
                    counts.shots.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
        let _ = welcome.your_ship;
        reader.abort();
        datagrams.abort();
        if rng.uniform() < 0.3 {
            // Mid-game, without a word: the handles dropped while shots may still be in flight.
            counts.vanished.fetch_add(1, Ordering::Relaxed);
            drop((conn, send));
        } else {
            let _ = send.finish();
            conn.close(0u32.into(), b"bye");
        }
        tokio::time::sleep(Duration::from_millis((rng.uniform() * 500.0) as u64)).await;
    }
    endpoint.close(0u32.into(), b"");
    Ok(())
}

/// The `p`-quantile of `v` (the sample at the rounded rank `(n - 1) p`).
pub(crate) fn percentile(mut v: Vec<f64>, p: f64) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let i = ((v.len() as f64 - 1.0) * p).round() as usize;
    Some(v[i])
}

/// Runs the soak; its figures as JSON.
pub fn run(args: &SoakArgs) -> anyhow::Result<Value> {
    let minutes = args.minutes.clamp(0.05, 24.0 * 60.0);
    let bin = args.server.clone().map_or_else(|| beside("swell-server"), Ok)?;
    let dir = std::env::temp_dir().join(format!("swell-soak-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir)?;
    let mut text = std::fs::read_to_string(&args.scene).with_context(|| format!("reading {}", args.scene.display()))?;
    if let Some(i) = text.find("\n[server]") {
        text.truncate(i);
    }
    text.push_str(&format!("\n[server]\non_disconnect = {{ keep_for_s = {GRACE_S:.1} }}\n"));
    let scene_path = dir.join("soak.toml");
    std::fs::write(&scene_path, &text)?;
    let scene = swell_shared::scene::parse(&text, "soak")?;
    let server = ServerProc::start(&bin, &scene_path, &dir, &["--max-clients-per-ip", "64"])?;
    let pid = server.child.id();
    let cert = std::fs::read(&server.cert)?;
    let started = Instant::now();
    let end = started + Duration::from_secs_f64(minutes * 60.0);
    let counts = Arc::new(Counts::default());
    let rss = Arc::new(Mutex::new(Vec::<(f64, u64)>::new()));
    let sampler = {
        let rss = rss.clone();
        std::thread::spawn(move || {
            while Instant::now() < end + Duration::from_secs_f64(SETTLE_S) {
                if let Some(kb) = rss_kb(pid) {
                    rss.lock().expect("rss").push((started.elapsed().as_secs_f64(), kb));
                }
                std::thread::sleep(Duration::from_secs(1));
            }
        })
    };
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    rt.block_on(async {
        let tasks: Vec<_> = (0..args.players.max(1))
            .map(|slot| tokio::spawn(player(slot, server.addr, cert.clone(), end, args.seed, counts.clone())))
            .collect();
        for t in tasks {
            t.await??;
        }
        anyhow::Ok(())
    })?;
    // Everyone is gone: wait out the grace (and a margin for the last closes to arrive).
    std::thread::sleep(Duration::from_secs_f64(SETTLE_S));
    let _ = sampler.join();
    let lines = server.lines();
    let last = lines.last().context("the server printed no status")?;
    let ships_end = last["ships"].as_array().map_or(0, Vec::len);
    let clients_end = last["clients"].as_u64().unwrap_or(u64::MAX);
    let late: Vec<f64> = lines.iter().filter_map(|l| l["tick_late_ms"].as_f64()).collect();
    let mean: Vec<f64> = lines.iter().filter_map(|l| l["tick_mean_ms"].as_f64()).collect();
    let most_ships = lines.iter().filter_map(|l| l["ships"].as_array().map(Vec::len)).max().unwrap_or(0);
    let rss = rss.lock().expect("rss").clone();
    let mb = |kb: u64| kb as f64 / 1024.0;
    let series: Vec<Value> =
        rss.iter().step_by(10).map(|(t, kb)| json!([(t * 10.0).round() / 10.0, mb(*kb)])).collect();
    // Memory after warm-up (the first 10 s load the sea and the first players) and at the end.
    let warm = rss.iter().find(|(t, _)| *t >= 10.0).or(rss.first()).map_or(0, |r| r.1);
    let peak = rss.iter().map(|r| r.1).max().unwrap_or(0);
    let last_rss = rss.last().map_or(0, |r| r.1);
    let n = |a: &AtomicU64| a.load(Ordering::Relaxed);
    let scene_ships = scene.ships.len();
    let report = json!({
        "minutes": minutes, "players_at_once": args.players, "joined": n(&counts.joined),
        "refused_or_failed": n(&counts.refused), "vanished": n(&counts.vanished), "shots_sent": n(&counts.shots),
        "snapshots_received": n(&counts.snapshots),
        "rss_mb": { "after_warm_up": mb(warm), "peak": mb(peak), "end": mb(last_rss), "series_every_10_s": series },
        "tick_mean_ms": percentile(mean.clone(), 0.5), "tick_late_p99_ms": percentile(late.clone(), 0.99),
        "tick_late_max_ms": late.iter().copied().fold(0.0, f64::max), "status_windows": lines.len(),
        "most_ships": most_ships, "scene_ships": scene_ships, "ships_at_end": ships_end, "clients_at_end": clients_end,
        "ships_conserved": ships_end == scene_ships && clients_end == 0,
        "command": format!("swell-report soak --minutes {minutes} --players {} --seed {}", args.players, args.seed),
    });
    // The server's log stays behind only when the soak fails (an early return above).
    drop(server);
    let _ = std::fs::remove_dir_all(&dir);
    Ok(report)
}
