//! A small delaying TCP proxy for tests: it listens, forwards each connection to a target,
//! holds every chunk a fixed delay in each direction, and can be paused (a cut link: nothing
//! crosses until it resumes, when what was held is delivered, as TCP would retransmit it).
//!
//! `tc netem` is not available on the test machines; this stands in for a slow WAN link
//! between hosts. It can listen inside a network namespace ([`DelayProxy::start_in`]).

use std::io::{Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, channel};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::netns::{NetnsError, in_namespace};

#[derive(Default)]
struct State {
    paused: Mutex<bool>,
    resumed: Condvar,
    stopping: AtomicBool,
    forwarded: AtomicU64,
    connections: AtomicU64,
    /// Every stream opened, so that stopping closes them all.
    streams: Mutex<Vec<TcpStream>>,
}

impl State {
    /// Blocks while paused; false once the proxy stops.
    fn wait_until_running(&self) -> bool {
        let mut paused = self.paused.lock().unwrap_or_else(|p| p.into_inner());
        while *paused && !self.stopping.load(Ordering::SeqCst) {
            paused = self.resumed.wait(paused).unwrap_or_else(|p| p.into_inner());
        }
        !self.stopping.load(Ordering::SeqCst)
    }
}

/// A running proxy; it stops, closing every connection, when dropped.
pub struct DelayProxy {
    address: SocketAddr,
    delay: Duration,
    state: Arc<State>,
    acceptor: Option<JoinHandle<()>>,
}

impl DelayProxy {
    /// Listens on `listen` (port 0: any free port) in this thread's namespace and forwards to
    /// `target`, `delay` each way.
    pub fn start(
        listen: SocketAddr,
        target: SocketAddr,
        delay: Duration,
    ) -> std::io::Result<DelayProxy> {
        DelayProxy::serve(TcpListener::bind(listen)?, target, delay, None)
    }

    /// The same, listening and dialling inside network namespace `namespace`.
    pub fn start_in(
        namespace: &str,
        listen: SocketAddr,
        target: SocketAddr,
        delay: Duration,
    ) -> Result<DelayProxy, NetnsError> {
        let listen_err = |e: std::io::Error| NetnsError::Enter {
            namespace: namespace.to_string(),
            message: format!("cannot listen on {listen}: {e}"),
        };
        let listener =
            in_namespace(namespace, || TcpListener::bind(listen))?.map_err(listen_err)?;
        DelayProxy::serve(listener, target, delay, Some(namespace.to_string())).map_err(listen_err)
    }

    fn serve(
        listener: TcpListener,
        target: SocketAddr,
        delay: Duration,
        namespace: Option<String>,
    ) -> std::io::Result<DelayProxy> {
        let address = listener.local_addr()?;
        let state = Arc::new(State::default());
        let shared = state.clone();
        // Polled, so that dropping the proxy ends the loop without a connection to wake it.
        listener.set_nonblocking(true)?;
        let acceptor = std::thread::spawn(move || {
            while !shared.stopping.load(Ordering::SeqCst) {
                match listener.accept() {
                    Ok((client, _)) => {
                        let _ = client.set_nonblocking(false);
                        let dial = || TcpStream::connect_timeout(&target, Duration::from_secs(5));
                        // The dialling socket must be made inside the proxy's namespace too.
                        let server = match &namespace {
                            Some(ns) => in_namespace(ns, dial)
                                .unwrap_or_else(|e| Err(std::io::Error::other(e.to_string()))),
                            None => dial(),
                        };
                        match server {
                            Ok(server) => connect(client, server, delay, &shared),
                            Err(e) => {
                                eprintln!("proxy {address}: cannot reach {target}: {e}");
                                let _ = client.shutdown(Shutdown::Both);
                            }
                        }
                    }
                    Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                        std::thread::sleep(Duration::from_millis(5));
                    }
                    Err(e) => {
                        eprintln!("proxy {address}: accept failed: {e}");
                        std::thread::sleep(Duration::from_millis(50));
                    }
                }
            }
        });
        Ok(DelayProxy {
            address,
            delay,
            state,
            acceptor: Some(acceptor),
        })
    }

    /// Where the proxy listens.
    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// The delay it adds to each chunk, each way.
    pub fn delay(&self) -> Duration {
        self.delay
    }

    /// Cuts the link: nothing is delivered either way until [`DelayProxy::resume`].
    pub fn pause(&self) {
        *self.state.paused.lock().unwrap_or_else(|p| p.into_inner()) = true;
    }

    /// Restores the link; what was held is delivered first.
    pub fn resume(&self) {
        *self.state.paused.lock().unwrap_or_else(|p| p.into_inner()) = false;
        self.state.resumed.notify_all();
    }

    /// Bytes delivered so far, both ways.
    pub fn bytes_forwarded(&self) -> u64 {
        self.state.forwarded.load(Ordering::SeqCst)
    }

    /// Connections accepted and forwarded so far.
    pub fn connections(&self) -> u64 {
        self.state.connections.load(Ordering::SeqCst)
    }
}

impl Drop for DelayProxy {
    fn drop(&mut self) {
        self.state.stopping.store(true, Ordering::SeqCst);
        self.state.resumed.notify_all();
        for stream in self
            .state
            .streams
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .drain(..)
        {
            let _ = stream.shutdown(Shutdown::Both);
        }
        if let Some(acceptor) = self.acceptor.take() {
            let _ = acceptor.join();
        }
    }
}

/// Forwards `client` <-> `server`, each way through its own delaying pipe.
fn connect(client: TcpStream, server: TcpStream, delay: Duration, state: &Arc<State>) {
    let _ = client.set_nodelay(true);
    let _ = server.set_nodelay(true);
    let clones = (client.try_clone(), server.try_clone());
    let (Ok(client_w), Ok(server_w)) = clones else {
        return;
    };
    {
        let mut streams = state.streams.lock().unwrap_or_else(|p| p.into_inner());
        streams.extend(
            [client.try_clone(), server.try_clone()]
                .into_iter()
                .flatten(),
        );
    }
    state.connections.fetch_add(1, Ordering::SeqCst);
    pipe(client, server_w, delay, state.clone());
    pipe(server, client_w, delay, state.clone());
}

/// A chunk read at some instant, or the end of the stream.
type Chunk = Option<(Instant, Vec<u8>)>;

/// Reads `from` on one thread and writes to `to` on another, each chunk no sooner than
/// `delay` after it was read; the reader never waits for the writer, so the delay is a
/// latency, not a rate limit.
fn pipe(mut from: TcpStream, to: TcpStream, delay: Duration, state: Arc<State>) {
    let (tx, rx) = channel::<Chunk>();
    std::thread::spawn(move || {
        let mut buffer = vec![0u8; 64 * 1024];
        loop {
            match from.read(&mut buffer) {
                Ok(0) | Err(_) => {
                    let _ = tx.send(None);
                    return;
                }
                Ok(n) => {
                    if tx
                        .send(Some((Instant::now(), buffer[..n].to_vec())))
                        .is_err()
                    {
                        return;
                    }
                }
            }
        }
    });
    std::thread::spawn(move || deliver(rx, to, delay, &state));
}

fn deliver(chunks: Receiver<Chunk>, mut to: TcpStream, delay: Duration, state: &State) {
    while let Ok(chunk) = chunks.recv() {
        let Some((read_at, bytes)) = chunk else {
            // The other side finished: pass the half-close on.
            let _ = to.shutdown(Shutdown::Write);
            return;
        };
        let due = read_at + delay;
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        }
        if !state.wait_until_running() {
            let _ = to.shutdown(Shutdown::Both);
            return;
        }
        // Counted before the write, so that a reader that has the bytes sees them counted.
        state
            .forwarded
            .fetch_add(bytes.len() as u64, Ordering::SeqCst);
        if to.write_all(&bytes).is_err() {
            let _ = to.shutdown(Shutdown::Both);
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An echo server on loopback; returns its address.
    fn echo_server() -> SocketAddr {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let address = listener.local_addr().unwrap();
        std::thread::spawn(move || {
            for stream in listener.incoming().flatten() {
                std::thread::spawn(move || {
                    let mut reader = stream.try_clone().unwrap();
                    let mut writer = stream;
                    let _ = std::io::copy(&mut reader, &mut writer);
                });
            }
        });
        address
    }

    fn round_trip(stream: &mut TcpStream, message: &[u8]) -> Vec<u8> {
        stream.write_all(message).unwrap();
        let mut back = vec![0u8; message.len()];
        stream.read_exact(&mut back).unwrap();
        back
    }

    #[test]
    fn each_way_is_held_at_least_the_delay_it_says() {
        let delay = Duration::from_millis(150);
        let proxy =
            DelayProxy::start("127.0.0.1:0".parse().unwrap(), echo_server(), delay).unwrap();
        assert_eq!(proxy.delay(), delay);
        let mut stream = TcpStream::connect(proxy.address()).unwrap();
        for round in 0..3 {
            let started = Instant::now();
            let message = format!("round {round}");
            assert_eq!(
                round_trip(&mut stream, message.as_bytes()),
                message.as_bytes()
            );
            // A lower bound only: a loaded machine may add to it, nothing may take from it.
            let took = started.elapsed();
            assert!(
                took >= 2 * delay,
                "round {round} took {took:?}, under 2 x {delay:?}"
            );
        }
        assert_eq!(proxy.connections(), 1);
        assert_eq!(proxy.bytes_forwarded(), 2 * 3 * "round 0".len() as u64);
    }

    #[test]
    fn a_paused_proxy_delivers_nothing_until_it_resumes() {
        let proxy = DelayProxy::start(
            "127.0.0.1:0".parse().unwrap(),
            echo_server(),
            Duration::ZERO,
        )
        .unwrap();
        let mut stream = TcpStream::connect(proxy.address()).unwrap();
        assert_eq!(round_trip(&mut stream, b"before"), b"before");
        proxy.pause();
        let forwarded = proxy.bytes_forwarded();
        stream.write_all(b"during").unwrap();
        stream
            .set_read_timeout(Some(Duration::from_millis(500)))
            .unwrap();
        let mut buffer = [0u8; 16];
        let read = stream.read(&mut buffer);
        assert!(
            matches!(&read, Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut)),
            "a byte crossed the cut link: {read:?}"
        );
        assert_eq!(proxy.bytes_forwarded(), forwarded);
        proxy.resume();
        stream
            .set_read_timeout(Some(Duration::from_secs(30)))
            .unwrap();
        let mut back = [0u8; 6];
        stream.read_exact(&mut back).unwrap();
        assert_eq!(&back, b"during");
    }

    #[test]
    fn dropping_the_proxy_closes_its_connections() {
        let proxy = DelayProxy::start(
            "127.0.0.1:0".parse().unwrap(),
            echo_server(),
            Duration::ZERO,
        )
        .unwrap();
        let mut stream = TcpStream::connect(proxy.address()).unwrap();
        assert_eq!(round_trip(&mut stream, b"x"), b"x");
        drop(proxy);
        stream
            .set_read_timeout(Some(Duration::from_secs(30)))
            .unwrap();
        let mut buffer = [0u8; 1];
        assert!(matches!(stream.read(&mut buffer), Ok(0) | Err(_)));
    }
}
