//! The real radio: one `crazyflie-link` connection per drone (reports
//! come back on it, and team frames go on it when there is no second
//! dongle), and, with a second Crazyradio, `crazyradio`'s no-ack send to
//! the broadcast address `FF:E7:E7:E7:E7` for team frames (one packet
//! reaches every drone on the channel). Nothing here scans: scanning
//! panics without a dongle in `crazyflie-link` 0.5, so the dongle is
//! looked for first and its absence is an error.

use std::time::Duration;

use crazyflie_link::{Connection, LinkContext, Packet};

use super::{LinkError, Transport};
use crate::config::RadioUri;

/// The broadcast address Crazyflies listen on beside their own.
pub const BROADCAST_ADDRESS: [u8; 5] = [0xFF, 0xE7, 0xE7, 0xE7, 0xE7];

/// CRTP header of the app channel (port 13, channel 2, link bits set as
/// cflib sets them).
pub const APP_HEADER: u8 = (dvg_frame::CRTP_PORT << 4) | (3 << 2) | dvg_frame::CRTP_CHANNEL;

pub struct Crazyradio {
    rt: tokio::runtime::Runtime,
    links: Vec<(u8, Connection)>,
    broadcast: Option<crazyradio::Crazyradio>,
}

fn radio_err(e: impl std::fmt::Display) -> LinkError {
    LinkError::Radio(e.to_string())
}

impl Crazyradio {
    /// Connects to every drone (agent index, URI); a second dongle, if
    /// plugged in, broadcasts on the drones' (shared) channel.
    pub fn open(drones: &[(u8, RadioUri)]) -> Result<Crazyradio, LinkError> {
        // rusb's global context panics when libusb cannot start (no USB
        // at all, as in a container): try a context of our own first.
        if let Err(e) = rusb::Context::new() {
            return Err(LinkError::NoUsb(e.to_string()));
        }
        let serials = std::panic::catch_unwind(crazyradio::Crazyradio::list_serials)
            .map_err(|_| LinkError::NoUsb("libusb failed".into()))?
            .unwrap_or_default();
        if serials.is_empty() {
            return Err(LinkError::NoDongle);
        }
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(radio_err)?;
        let ctx = LinkContext::new();
        let mut links = Vec::new();
        for (agent, uri) in drones {
            let c = rt
                .block_on(ctx.open_link(&uri.text))
                .map_err(|e| LinkError::Radio(format!("{}: {e}", uri.text)))?;
            links.push((*agent, c));
        }
        let broadcast = if serials.len() > 1 {
            let mut r = crazyradio::Crazyradio::open_nth(1).map_err(radio_err)?;
            if let Some((_, uri)) = drones.first() {
                r.set_channel(crazyradio::Channel::from_number(uri.channel).map_err(radio_err)?)
                    .map_err(radio_err)?;
            }
            r.set_datarate(crazyradio::Datarate::Dr2M)
                .map_err(radio_err)?;
            r.set_address(&BROADCAST_ADDRESS).map_err(radio_err)?;
            r.set_ack_enable(false).map_err(radio_err)?;
            Some(r)
        } else {
            None
        };
        Ok(Crazyradio {
            rt,
            links,
            broadcast,
        })
    }
}

impl Transport for Crazyradio {
    fn broadcast(&mut self, _now_ms: u64, packet: &[u8]) -> Result<(), LinkError> {
        if let Some(r) = &mut self.broadcast {
            let mut raw = vec![APP_HEADER];
            raw.extend_from_slice(packet);
            return r.send_packet_no_ack(&raw).map_err(radio_err);
        }
        for (_, c) in &self.links {
            let p = Packet::new(
                dvg_frame::CRTP_PORT,
                dvg_frame::CRTP_CHANNEL,
                packet.to_vec(),
            );
            self.rt.block_on(c.send_packet(p)).map_err(radio_err)?;
        }
        Ok(())
    }

    fn receive(&mut self, _now_ms: u64) -> Result<Vec<(u8, Vec<u8>)>, LinkError> {
        let mut out = Vec::new();
        for (agent, c) in &self.links {
            while let Ok(Ok(p)) = self
                .rt
                .block_on(async { tokio::time::timeout(Duration::ZERO, c.recv_packet()).await })
            {
                if p.get_port() == dvg_frame::CRTP_PORT
                    && p.get_channel() == dvg_frame::CRTP_CHANNEL
                {
                    out.push((*agent, p.get_data().clone()));
                }
            }
        }
        Ok(out)
    }
}
