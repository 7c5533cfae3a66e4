//! CRTP over UDP in the format of cflib's udp driver
//! (`cflib/crtp/udpdriver.py`): one CRTP packet per datagram, byte 0 the
//! CRTP header, then the payload; a lone `0xFF` is the driver's scan
//! probe. [`UdpCrtp`] is the host's end (one socket, a drone per
//! address); [`UdpDrone`] serves one simulated drone, so cflib (or
//! host-link) can connect to `udp://HOST:PORT`.

use std::net::{SocketAddr, UdpSocket};

use dvg_app::{App, DvgEstimate};

use super::crazyradio::APP_HEADER;
use super::{LinkError, Transport};

/// Whether a CRTP header is the app channel's (port 13, channel 2; the
/// link bits are ignored).
pub fn is_app_channel(header: u8) -> bool {
    header >> 4 == dvg_frame::CRTP_PORT && header & 0x03 == dvg_frame::CRTP_CHANNEL
}

/// The host's end: team frames go to every drone's address.
pub struct UdpCrtp {
    socket: UdpSocket,
    drones: Vec<(u8, SocketAddr)>,
}

impl UdpCrtp {
    pub fn open(drones: &[(u8, SocketAddr)]) -> Result<UdpCrtp, LinkError> {
        let socket = UdpSocket::bind("127.0.0.1:0")?;
        socket.set_nonblocking(true)?;
        Ok(UdpCrtp {
            socket,
            drones: drones.to_vec(),
        })
    }
}

impl Transport for UdpCrtp {
    fn broadcast(&mut self, _now_ms: u64, packet: &[u8]) -> Result<(), LinkError> {
        let mut raw = vec![APP_HEADER];
        raw.extend_from_slice(packet);
        for (_, addr) in &self.drones {
            self.socket.send_to(&raw, addr)?;
        }
        Ok(())
    }

    fn receive(&mut self, _now_ms: u64) -> Result<Vec<(u8, Vec<u8>)>, LinkError> {
        let mut out = Vec::new();
        let mut buf = [0u8; 64];
        loop {
            match self.socket.recv_from(&mut buf) {
                Ok((n, from)) => {
                    let Some(agent) = self.drones.iter().find(|d| d.1 == from).map(|d| d.0) else {
                        continue;
                    };
                    if n >= 1 && is_app_channel(buf[0]) {
                        out.push((agent, buf[1..n].to_vec()));
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => return Ok(out),
                Err(e) => return Err(e.into()),
            }
        }
    }
}

/// One simulated drone on a UDP socket: the app's own code on every
/// app-channel datagram, its report sent back to whoever sent the frame.
pub struct UdpDrone<'a> {
    socket: UdpSocket,
    pub app: App<'a>,
}

impl<'a> UdpDrone<'a> {
    pub fn bind(addr: SocketAddr, app: App<'a>) -> Result<UdpDrone<'a>, LinkError> {
        let socket = UdpSocket::bind(addr)?;
        socket.set_read_timeout(Some(std::time::Duration::from_millis(10)))?;
        Ok(UdpDrone { socket, app })
    }

    pub fn local_addr(&self) -> Result<SocketAddr, LinkError> {
        Ok(self.socket.local_addr()?)
    }

    /// Serves datagrams until `until_ms` (a 10 ms loop, as the app task's);
    /// `now` gives the drone's clock in ms. Returns the frames stepped.
    pub fn serve(&mut self, now: &dyn Fn() -> u32, until_ms: u32) -> Result<u32, LinkError> {
        let mut buf = [0u8; 64];
        while now() < until_ms {
            match self.socket.recv_from(&mut buf) {
                Ok((1, from)) if buf[0] == 0xFF => {
                    // cflib's scan probe: any answer says a drone is here.
                    self.socket.send_to(&[0xFF], from)?;
                }
                Ok((n, from)) if n >= 1 && is_app_channel(buf[0]) => {
                    let c = self.app.on_packet(&buf[1..n], now(), f32::NAN);
                    if c.answered == 1 {
                        let mut raw = vec![APP_HEADER];
                        raw.extend_from_slice(&self.app.report(&DvgEstimate::default()));
                        self.socket.send_to(&raw, from)?;
                    }
                }
                Ok(_) => {}
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    self.app.tick(now());
                }
                Err(e) => return Err(e.into()),
            }
        }
        Ok(self.app.stats.frames)
    }
}
