//! Arbitrary bytes as a byte stream → `wire::FrameReader` → `Request`/`Response` decode →
//! a `wire::node::Node` (reset to the golden episode first).
//!
//! Properties: no panic; every decoded request/response re-encodes to a frame that decodes to
//! an equal value (compared by bytes); a request the node rejects leaves its episode (belief,
//! limits) exactly as it was.
#![no_main]
use cisense_runtime::wire::node::Node;
use cisense_runtime::wire::{golden, FrameReader, Request, Response, MAX_FRAME};
use libfuzzer_sys::fuzz_target;

fn reencode_req(r: &Request) {
    let mut a = [0u8; MAX_FRAME];
    let mut b = [0u8; MAX_FRAME];
    let mut s = [0u8; MAX_FRAME];
    let ea = r.encode(&mut a).expect("a decoded request re-encodes");
    let back = Request::decode_frame(ea, &mut s).expect("and decodes");
    let eb = back.encode(&mut b).expect("re-encode");
    assert_eq!(ea, eb);
}

fn reencode_resp(r: &Response) {
    let mut a = [0u8; MAX_FRAME];
    let mut b = [0u8; MAX_FRAME];
    let mut s = [0u8; MAX_FRAME];
    let ea = r.encode(&mut a).expect("a decoded response re-encodes");
    let back = Response::decode_frame(ea, &mut s).expect("and decodes");
    let eb = back.encode(&mut b).expect("re-encode");
    assert_eq!(ea, eb);
}

fuzz_target!(|data: &[u8]| {
    let mut node = Node::default();
    let _ = node.handle(&Request::Reset(golden::GoldenEpisode::new(1).reset(0)));
    let mut reader: Box<FrameReader> = Box::default();
    let mut scratch = vec![0u8; MAX_FRAME];
    // The same bytes as one whole frame, too (the non-streaming door).
    let _ = Request::decode_frame(data, &mut scratch);
    let _ = Response::decode_frame(data, &mut scratch);
    for &byte in data.iter().chain(std::iter::once(&0)) {
        let Some(body) = reader.push(byte) else {
            continue;
        };
        if let Ok(b) = body {
            if let Ok(r) = Response::decode(b) {
                reencode_resp(&r);
            }
        }
        let req = body.and_then(Request::decode);
        if let Ok(r) = &req {
            reencode_req(r);
        }
        let before = node.episode().cloned();
        let resp = match &req {
            Ok(r) => node.handle(r),
            Err(e) => node.handle_body(Err(*e)),
        };
        if matches!(resp, Response::Error(_)) {
            assert_eq!(
                node.episode(),
                before.as_ref(),
                "a rejected request changed state"
            );
        }
        let mut out = [0u8; MAX_FRAME];
        resp.encode(&mut out).expect("every response fits a frame");
    }
});
