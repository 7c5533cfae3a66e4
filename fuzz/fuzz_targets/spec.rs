//! Arbitrary bytes as a `.tl` file: parse, check, normalise, decompose and
//! render must never panic; errors must point inside the input.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    match dvgc::spec_to_dvg(&dvgc::Source::new("fuzz.tl", text.as_ref())) {
        Ok((_, dvg)) => {
            let _ = dvg.to_text();
            let _ = dvg.to_json();
            let _ = dvg.to_dot();
        }
        Err(e) => {
            assert!(e.span.start <= e.span.end && e.span.end <= text.len());
            let _ = e.render();
        }
    }
});
