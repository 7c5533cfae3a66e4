//! Arbitrary bytes as a blob: `Runtime::new` must reject them or give a
//! runtime whose steps never panic. Inputs whose payload CRC is wrong are
//! re-framed with the right CRC half the time, so the fuzzer also reaches
//! the decoder and the validators behind the checksum. Valid blobs are
//! stepped with grid cells and with states of the blob's own dimension
//! (finite, extreme and NaN), so network blobs reach the kernels.
#![no_main]

use dvg_runtime::blob::{crc32, HEADER_BYTES, VERSION};
use dvg_runtime::Runtime;
use libfuzzer_sys::fuzz_target;

fn drive(blob: &[u8]) {
    if let Ok(mut rt) = Runtime::new(blob) {
        for r in 0..6 {
            for c in 0..10 {
                let _ = rt.step(&[r as f32, c as f32]);
                let _ = rt.step(&[c as f32 - 2.0, f32::NAN]);
            }
        }
        let dim = usize::from(rt.blob().payload.state_dim);
        let mut state = vec![0.0f32; dim];
        for k in 0..8 {
            for (i, x) in state.iter_mut().enumerate() {
                *x = match k {
                    0 => 0.0,
                    1 => 1e30,
                    2 => -1e30,
                    3 if i == 0 => f32::NAN,
                    _ => ((i * 7 + k * 13) % 23) as f32 * 0.5 - 5.0,
                };
            }
            let _ = rt.step(&state);
        }
    }
}

fuzz_target!(|data: &[u8]| {
    drive(data);
    if data.len() >= HEADER_BYTES && data[0] & 1 == 1 {
        let mut framed = data.to_vec();
        framed[..4].copy_from_slice(b"DVGB");
        framed[4..6].copy_from_slice(&VERSION.to_le_bytes());
        framed[6..8].copy_from_slice(&[0, 0]);
        let n = (framed.len() - HEADER_BYTES) as u32;
        framed[8..12].copy_from_slice(&n.to_le_bytes());
        let crc = crc32(&framed[HEADER_BYTES..]);
        framed[12..16].copy_from_slice(&crc.to_le_bytes());
        drive(&framed);
    }
});
