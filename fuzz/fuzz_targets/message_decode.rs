//! Arbitrary bytes → postcard `Message` (and `Action`): no panic; decode → encode is a fixpoint.
//!
//! Note: `Action`'s serde derive does not range-check its indices, so only the wire layer's
//! re-check (`wire::Response::decode`) makes a decoded action safe; this target therefore uses
//! only the checked accessors of a decoded `Action`.
#![no_main]
use cisense_runtime::{Action, Message};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(m) = postcard::from_bytes::<Message>(data) {
        let mut a = [0u8; cisense_runtime::message::MESSAGE_MAX_BYTES];
        let e = postcard::to_slice(&m, &mut a).expect("re-encode");
        let back: Message = postcard::from_bytes(e).expect("decode");
        assert_eq!(back, m);
    }
    if let Ok(a) = postcard::from_bytes::<Action>(data) {
        // The checked door: an out-of-range index is an error, never a panic.
        if let Ok(ok) = Action::new(a.speed_index(), a.turn_index()) {
            assert_eq!(Action::from_joint(ok.joint()), Ok(ok));
        }
    }
});
