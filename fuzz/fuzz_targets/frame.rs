//! The drone's frame receiver and the host's report reader on arbitrary
//! packet sequences: the input is split into packets at its 0xA5 bytes.
//! One packet in four is replaced by a genuine one (a sync, or a fragment
//! of a frame with the fuzzer's values), so the fuzzer also reaches the
//! states after an accepted packet. Nothing may panic; a completed frame
//! always has the receiver's dimension.
#![no_main]

use dvg_frame::auth::CounterSource;
use dvg_frame::report::ReportReader;
use dvg_frame::state::{encode, Received, Receiver};
use dvg_frame::{sync, Key};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let key = Key::new(1, &[7; 16]);
    let dim = usize::from(data.first().copied().unwrap_or(0) % 101);
    let mut rx = Receiver::new(key.clone(), dim);
    let mut reports = ReportReader::new(key.clone());
    let mut counter = CounterSource::starting_at(1 + u32::from(data.get(1).copied().unwrap_or(0)) * 1000);
    for (i, packet) in data.split(|&b| b == 0xA5).enumerate() {
        if i % 4 == 3 {
            if packet.len() % 2 == 0 {
                if let Some(s) = sync::encode(&key, &mut counter) {
                    let _ = rx.push(&s);
                }
            } else {
                let values: Vec<f32> = packet.iter().map(|&b| f32::from(b) - 100.0).take(dim).collect();
                if let Ok(e) = encode(&key, &mut counter, packet.len() as u8, &values) {
                    for p in e.packets() {
                        if let Ok(Received::Frame(f)) = rx.push(p) {
                            assert_eq!(f.state.len(), dim);
                        }
                    }
                }
            }
            continue;
        }
        if let Ok(Received::Frame(f)) = rx.push(packet) {
            assert_eq!(f.state.len(), dim);
        }
        let _ = reports.read(packet, counter.peek().saturating_sub(1));
    }
});
