//! Fuzzes the BML parser and scheduler, and the streaming realizer: any text must parse
//! or fail with a positioned error, and whatever is accepted must schedule with finite,
//! ordered sync times. Run with `cargo fuzz run bml_parse_schedule -s none` (stable).
#![no_main]

use gestus::bml::{feedback_xml, parse, schedule, DefaultTiming, Realizer, ScheduleConfig};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let doc = match parse(text, "fuzz") {
        Ok(doc) => doc,
        Err(e) => {
            assert!(e.pos.line >= 1);
            return;
        }
    };
    let s = schedule(&doc, &DefaultTiming, &ScheduleConfig::default());
    for b in &s.behaviours {
        assert!(b.times.iter().all(|t| t.is_finite() && *t >= 0.0));
        assert!(b.times.windows(2).all(|w| w[0] <= w[1]));
    }
    // The same blocks streamed into a realizer at staggered times, one interrupted.
    let mut r = Realizer::new(DefaultTiming, ScheduleConfig::default());
    let mut out = Vec::new();
    for (i, block) in doc.blocks.iter().enumerate() {
        let now = i as f64 * 0.5;
        r.advance(now - 0.5, now, &mut out);
        r.submit(block, now);
        if i == 1 {
            r.interrupt(&doc.blocks[0].id, now + 0.1);
        }
    }
    r.advance(0.0, f64::INFINITY, &mut out);
    let _ = serde_json::to_string(&r.schedule());
    for fb in s.feedback.iter().chain(&out) {
        assert!(roxmltree::Document::parse(&feedback_xml(fb)).is_ok());
    }
});
