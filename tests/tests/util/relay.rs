//! A UDP relay with latency, jitter and loss between one client and one server, on
//! 127.0.0.1 (a link conditioner for the multi-process tests). Bounded: it stops when
//! dropped or after its lifetime.

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Link conditions, per direction.
#[derive(Debug, Clone, Copy)]
pub struct Link {
    /// One-way latency.
    pub latency: Duration,
    /// Uniform jitter added to the latency, in [-jitter, +jitter].
    pub jitter: Duration,
    /// Probability that a datagram is dropped.
    pub loss: f64,
    /// Seed of the relay's draws.
    pub seed: u64,
}

/// A running relay; the client connects to [`Relay::addr`].
#[derive(Debug)]
pub struct Relay {
    /// Where the client sends.
    pub addr: SocketAddr,
    stop: Arc<AtomicBool>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

struct Draws(u64);
impl Draws {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

impl Relay {
    /// Starts relaying to `server` for at most `lifetime`.
    pub fn start(server: SocketAddr, link: Link, lifetime: Duration) -> Relay {
        Relay::start_at("127.0.0.1:0".parse().expect("address"), server, link, lifetime)
    }

    /// [`Relay::start`] with the front on a given address (to cut a link and restore it on
    /// the same port).
    pub fn start_at(front: SocketAddr, server: SocketAddr, link: Link, lifetime: Duration) -> Relay {
        let front = UdpSocket::bind(front).expect("bind relay front");
        let back = UdpSocket::bind("127.0.0.1:0").expect("bind relay back");
        back.connect(server).expect("connect relay back");
        for s in [&front, &back] {
            s.set_read_timeout(Some(Duration::from_millis(1))).expect("timeout");
        }
        let addr = front.local_addr().expect("addr");
        let client: Arc<Mutex<Option<SocketAddr>>> = Arc::default();
        let stop = Arc::new(AtomicBool::new(false));
        let deadline = Instant::now() + lifetime;
        let (front, back) = (Arc::new(front), Arc::new(back));
        let mut threads = Vec::new();
        for dir in 0..2 {
            let (front, back, client, stop) = (front.clone(), back.clone(), client.clone(), stop.clone());
            threads.push(std::thread::spawn(move || {
                let mut draws = Draws(link.seed ^ ((dir as u64 + 1) * 0x1234_5678));
                let mut queue: BinaryHeap<Reverse<(Instant, u64, Vec<u8>)>> = BinaryHeap::new();
                let mut buf = vec![0u8; 65_536];
                let mut n = 0u64;
                while !stop.load(Ordering::Relaxed) && Instant::now() < deadline {
                    let got = if dir == 0 {
                        front.recv_from(&mut buf).ok().map(|(len, from)| {
                            *client.lock().expect("lock") = Some(from);
                            len
                        })
                    } else {
                        back.recv(&mut buf).ok()
                    };
                    if let Some(len) = got {
                        if draws.next() >= link.loss {
                            let j = (draws.next() * 2.0 - 1.0) * link.jitter.as_secs_f64();
                            let delay = (link.latency.as_secs_f64() + j).max(0.0);
                            n += 1;
                            queue.push(Reverse((
                                Instant::now() + Duration::from_secs_f64(delay),
                                n,
                                buf[..len].to_vec(),
                            )));
                        }
                    }
                    while queue.peek().is_some_and(|Reverse((due, _, _))| *due <= Instant::now()) {
                        let Reverse((_, _, data)) = queue.pop().expect("peeked");
                        if dir == 0 {
                            let _ = back.send(&data);
                        } else if let Some(c) = *client.lock().expect("lock") {
                            let _ = front.send_to(&data, c);
                        }
                    }
                }
            }));
        }
        Relay { addr, stop, threads }
    }
}

impl Drop for Relay {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}
