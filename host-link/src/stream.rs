//! The host's side of the protocol: the team key from its file, a frame
//! counter that never goes back (leased ahead in a file, so a restarted
//! host-link starts above every counter it ever used), and the packets of
//! one control step — a sync when one is due, then every fragment of the
//! frame, each sent `repeats` times in a row (a copy after the first is
//! refused by the drone as a replay, harmlessly; a copy saves the frame
//! when the first was lost, as crazyswarm2 repeats its broadcasts).

use std::path::{Path, PathBuf};

use dvg_frame::auth::{parse_key_text, CounterSource};
use dvg_frame::state::{self, EncodeError};
use dvg_frame::{sync, Key};

/// Counters reserved in the counter file at a time.
pub const LEASE: u32 = 100_000;

#[derive(Debug, thiserror::Error)]
pub enum StreamError {
    #[error("cannot read the key file `{0}`: {1}")]
    KeyRead(PathBuf, std::io::Error),
    #[error("the key file `{0}` is not a team key: {1}")]
    KeyText(PathBuf, dvg_frame::auth::KeyTextError),
    #[error("counter file `{0}`: {1}")]
    Counter(PathBuf, String),
    #[error(
        "the frame counter is spent: make a new key (`host-link keygen`) and rebuild the firmware"
    )]
    Spent,
    #[error("the state has more numbers than a frame carries ({max})", max = state::MAX_STATE)]
    TooLong,
}

/// Reads a team key file.
pub fn read_key(path: &Path) -> Result<Key, StreamError> {
    let text = std::fs::read_to_string(path).map_err(|e| StreamError::KeyRead(path.into(), e))?;
    let (id, bytes) = parse_key_text(&text).map_err(|e| StreamError::KeyText(path.into(), e))?;
    Ok(Key::new(id, &bytes))
}

/// A fresh key file's text: id and 16 bytes from the OS's randomness.
pub fn new_key_text(id: u8) -> Result<String, std::io::Error> {
    use std::io::Read;
    let mut bytes = [0u8; 16];
    std::fs::File::open("/dev/urandom")?.read_exact(&mut bytes)?;
    let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
    Ok(format!("{}:{hex}\n", id & 0x0F))
}

/// Where counters come from: a file (real flights) or memory (simulations
/// and tests, which start at 1 like a freshly keyed team).
#[derive(Debug)]
pub struct Counter {
    source: CounterSource,
    file: Option<(PathBuf, u32)>,
}

impl Counter {
    pub fn in_memory(start: u32) -> Counter {
        Counter {
            source: CounterSource::starting_at(start),
            file: None,
        }
    }

    /// Starts above the lease recorded in `path` (0 if there is none) and
    /// records a new lease before using it.
    pub fn leased(path: &Path) -> Result<Counter, StreamError> {
        let bad = |m: String| StreamError::Counter(path.into(), m);
        let used: u32 = match std::fs::read_to_string(path) {
            Ok(t) => t.trim().parse().map_err(|_| {
                bad(format!(
                    "`{}` is not a counter; delete the file only if every drone was rebooted since",
                    t.trim()
                ))
            })?,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => 0,
            Err(e) => return Err(bad(e.to_string())),
        };
        let start = used.checked_add(1).ok_or(StreamError::Spent)?;
        let mut c = Counter {
            source: CounterSource::starting_at(start),
            file: Some((path.into(), used)),
        };
        c.source()?;
        Ok(c)
    }

    /// The counter the next packet is signed with.
    pub fn peek(&self) -> u32 {
        self.source.peek()
    }

    /// The source to sign with, the lease renewed first when the next
    /// frame (at most 11 counters) could pass it.
    fn source(&mut self) -> Result<&mut CounterSource, StreamError> {
        if let Some((path, lease)) = &mut self.file {
            let next = self.source.peek();
            if next.saturating_add(16) > *lease {
                let new = next.checked_add(LEASE).ok_or(StreamError::Spent)?;
                std::fs::write(&*path, format!("{new}\n"))
                    .map_err(|e| StreamError::Counter(path.clone(), e.to_string()))?;
                *lease = new;
            }
        }
        Ok(&mut self.source)
    }
}

/// Builds the packets of each control step.
#[derive(Debug)]
pub struct Streamer {
    key: Key,
    counter: Counter,
    repeats: u32,
    sync_every_ms: u64,
    last_sync_ms: Option<u64>,
    /// The last signed counter (what a report's counter is at most).
    last_sent: u32,
}

impl Streamer {
    pub fn new(key: Key, counter: Counter, repeats: u32, sync_every_ms: u64) -> Self {
        Streamer {
            key,
            counter,
            repeats: repeats.max(1),
            sync_every_ms,
            last_sync_ms: None,
            last_sent: 0,
        }
    }

    pub fn key(&self) -> &Key {
        &self.key
    }

    /// The last counter signed.
    pub fn last_sent(&self) -> u32 {
        self.last_sent
    }

    /// The packets for `state` at `now_ms` with the team's node hint, in
    /// sending order (the frame, then a sync when one is due), and the
    /// frame's sequence number. A fresh drone (counter 0) follows from the
    /// first frame while the host has signed fewer than 65 535 packets,
    /// and from the first sync after that.
    pub fn step(
        &mut self,
        now_ms: u64,
        hint: u8,
        state: &[f32],
    ) -> Result<(Vec<Vec<u8>>, u32), StreamError> {
        let mut out = Vec::new();
        let e =
            state::encode(&self.key, self.counter.source()?, hint, state).map_err(|e| match e {
                EncodeError::TooLong => StreamError::TooLong,
                EncodeError::CounterSpent => StreamError::Spent,
            })?;
        for p in e.packets() {
            for _ in 0..self.repeats {
                out.push(p.to_vec());
            }
        }
        // The sync goes after the frame, so a frame always takes the same
        // air time and arrives at the same point of each period.
        let due = self
            .last_sync_ms
            .is_none_or(|t| now_ms.saturating_sub(t) >= self.sync_every_ms);
        if due {
            let s = sync::encode(&self.key, self.counter.source()?).ok_or(StreamError::Spent)?;
            for _ in 0..self.repeats {
                out.push(s.to_vec());
            }
            self.last_sync_ms = Some(now_ms);
        }
        self.last_sent = self.counter.peek().saturating_sub(1);
        Ok((out, e.seq))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_restarted_host_starts_above_every_counter_it_used() {
        let dir = std::env::temp_dir().join(format!("hostlink-counter-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("team.counter");
        let _ = std::fs::remove_file(&path);
        let key = Key::new(0, &[1; 16]);
        let mut s = Streamer::new(key.clone(), Counter::leased(&path).unwrap(), 1, 500);
        let mut last = 0;
        for t in 0..30_000u64 {
            let (_, seq) = s.step(t * 10, 0xFF, &[0.0; 35]).unwrap();
            assert!(seq > last);
            last = s.last_sent();
        }
        assert!(last > LEASE, "the lease was renewed on the way: {last}");
        let recorded: u32 = std::fs::read_to_string(&path)
            .unwrap()
            .trim()
            .parse()
            .unwrap();
        assert!(recorded >= last, "the file covers every used counter");
        let mut again = Streamer::new(key, Counter::leased(&path).unwrap(), 1, 500);
        let (_, seq) = again.step(0, 0xFF, &[0.0; 3]).unwrap();
        assert!(seq > last);
        std::fs::write(&path, "seven\n").unwrap();
        assert!(Counter::leased(&path)
            .unwrap_err()
            .to_string()
            .contains("not a counter"));
    }

    #[test]
    fn a_step_sends_a_sync_when_due_and_every_fragment_repeated() {
        let mut s = Streamer::new(Key::new(0, &[1; 16]), Counter::in_memory(1), 3, 500);
        let (p, seq) = s.step(0, 2, &[0.5; 15]).unwrap();
        // 2 fragments ×3, then the sync ×3.
        assert_eq!(p.len(), 9);
        assert_eq!(seq, 1);
        assert_eq!(p[6][0] >> 4, 2, "the sync last");
        assert_eq!(p[3], p[5]);
        let (p, _) = s.step(200, 2, &[0.5; 15]).unwrap();
        assert_eq!(p.len(), 6, "no sync 200 ms later");
        let (p, _) = s.step(500, 2, &[0.5; 15]).unwrap();
        assert_eq!(p.len(), 9, "a sync every 500 ms");
        assert!(new_key_text(3).unwrap().starts_with("3:"));
        assert_eq!(new_key_text(3).unwrap().trim().len(), 34);
    }
}
