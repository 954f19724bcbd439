use super::node::{NoPolicy, Node};
use super::*;
use crate::belief::NEVER;
use crate::config::{HIDDEN, LIDAR_RAYS};
use std::vec::Vec as StdVec;

fn frame() -> Frame {
    let mut f = Frame {
        robot: 1,
        step: 5,
        x: 10.0,
        y: 20.0,
        heading: 1.0,
        speed: 1.5,
        lidar: [3.0; LIDAR_RAYS],
        detections: Vec::new(),
    };
    f.detections
        .push(Detection {
            id: 3,
            x: 12.0,
            y: 21.0,
            heading: 0.5,
            speed: 1.2,
        })
        .unwrap();
    f
}

fn samples() -> StdVec<Request> {
    let mut ep = golden::GoldenEpisode::new(7);
    let mut act = Act {
        step: 3,
        messages: Vec::new(),
    };
    for r in 0..3u8 {
        let mut m = Message {
            robot: r,
            step: 3,
            ..Message::default()
        };
        for (i, h) in m.h_ego.iter_mut().enumerate() {
            *h = crate::q::Q15::from_bits((i as i16 - 32) * 997 + i16::from(r));
        }
        for id in 0..r {
            m.detections
                .push(crate::message::WireDetection {
                    id: u16::from(id),
                    x_mm: 12_000 + i32::from(r),
                    y_mm: -1_500,
                    heading: 60_000,
                    speed_mm_s: 900,
                })
                .unwrap();
        }
        act.messages.push(m).unwrap();
    }
    std::vec![
        Request::Reset(ep.reset(2)),
        Request::Observe(frame()),
        Request::Act(act),
        Request::Belief(ep.next_step()),
        Request::Stats,
        Request::Shutdown(3),
        Request::Shield(ShieldChunk {
            nx: 8,
            ny: 4,
            cell: 0.25,
            kin: crate::shield::Kinematics::new(
                1.0,
                crate::action::DEFAULT_SPEEDS,
                crate::action::DEFAULT_TURNS,
                2.0,
                1.0,
                0.3,
            )
            .unwrap(),
            offset: 0,
            bits: Vec::from_slice(&[0x0f, 0xf0, 0x81, 0x18]).unwrap(),
        }),
    ]
}

fn responses() -> StdVec<Response> {
    let mut node = Node::default();
    let mut ep = golden::GoldenEpisode::new(7);
    let ready = node.handle(&Request::Reset(ep.reset(0)));
    let est = node.handle(&Request::Belief(ep.next_step()));
    std::vec![
        ready,
        Response::Message(Message {
            robot: 4,
            step: 9,
            h_ego: [crate::q::Q15::MIN; HIDDEN],
            detections: Vec::from_slice(&[crate::message::WireDetection {
                id: 2,
                x_mm: -7,
                y_mm: 40_000,
                heading: 1,
                speed_mm_s: 0,
            }])
            .unwrap(),
        }),
        Response::Action(ActionReply {
            robot: 1,
            step: 2,
            action: Action::new(2, 1).unwrap(),
        }),
        est,
        Response::Stats(node.stats()),
        Response::Error(ErrorReply {
            class: ErrorClass::Frame,
            detail: 0x0009_0003,
        }),
        Response::ShieldAck(ShieldAck {
            received: 2048,
            total: 6400,
        }),
    ]
}

fn enc_req(r: &Request) -> StdVec<u8> {
    let mut out = [0u8; MAX_FRAME];
    r.encode(&mut out).unwrap().to_vec()
}

fn enc_resp(r: &Response) -> StdVec<u8> {
    let mut out = [0u8; MAX_FRAME];
    r.encode(&mut out).unwrap().to_vec()
}

#[test]
fn round_trip_every_kind() {
    let mut scratch = [0u8; MAX_FRAME];
    for r in samples() {
        let bytes = enc_req(&r);
        assert_eq!(bytes.last(), Some(&0));
        assert!(!bytes[..bytes.len() - 1].contains(&0));
        assert_eq!(Request::decode_frame(&bytes, &mut scratch).unwrap(), r);
    }
    for r in responses() {
        let bytes = enc_resp(&r);
        assert_eq!(Response::decode_frame(&bytes, &mut scratch).unwrap(), r);
    }
}

#[test]
fn stream_reader_splits_and_resyncs() {
    let mut stream = StdVec::new();
    stream.extend_from_slice(&[0x13, 0x37]); // garbage before the first delimiter
    stream.push(0);
    stream.push(0); // empty frame: skipped
    for r in samples() {
        stream.extend(enc_req(&r));
    }
    let mut reader: FrameReader = FrameReader::new();
    let mut got = StdVec::new();
    for b in stream {
        if let Some(body) = reader.push(b) {
            got.push(body.and_then(Request::decode));
        }
    }
    assert_eq!(got.len(), samples().len() + 1);
    assert!(got[0].is_err()); // the garbage
    for (g, want) in got[1..].iter().zip(samples()) {
        assert_eq!(g.as_ref().unwrap(), &want);
    }
}

#[test]
fn reader_overflow_is_an_error_then_recovers() {
    let mut reader: FrameReader<16> = FrameReader::new();
    for _ in 0..40 {
        assert!(reader.push(7).is_none());
    }
    assert_eq!(reader.push(0).unwrap(), Err(DecodeError::Overflow));
    let bytes = enc_req(&Request::Stats);
    let mut last = None;
    for b in bytes {
        if let Some(r) = reader.push(b) {
            last = Some(r.and_then(Request::decode));
        }
    }
    assert_eq!(last, Some(Ok(Request::Stats)));
}

#[test]
fn every_truncation_is_rejected() {
    let mut scratch = [0u8; MAX_FRAME];
    for r in samples() {
        let bytes = enc_req(&r);
        let body = bytes.len() - 1;
        for n in 0..body {
            assert!(
                Request::decode_frame(&bytes[..n], &mut scratch).is_err(),
                "{:?} truncated to {n}",
                r.kind()
            );
        }
    }
}

#[test]
fn every_single_bit_flip_is_rejected() {
    let mut scratch = [0u8; MAX_FRAME];
    for r in samples() {
        let bytes = enc_req(&r);
        let n = bytes.len() - 1; // flip inside the frame, not the delimiter
        for i in 0..n {
            for bit in 0..8 {
                let mut b = bytes.clone();
                b[i] ^= 1 << bit;
                // A flip to 0x00 splits the frame: decode the part before it.
                let cut = b.iter().position(|&x| x == 0).unwrap_or(b.len());
                assert!(
                    Request::decode_frame(&b[..cut], &mut scratch).is_err(),
                    "kind {:#x}: flip of byte {i} bit {bit} was accepted",
                    r.kind()
                );
            }
        }
    }
}

#[test]
fn body_flips_give_bad_crc() {
    // Below the COBS layer every single-bit error is a CRC error.
    let bytes = enc_req(&samples()[1]);
    let mut scratch = [0u8; MAX_FRAME];
    let body = unframe(&bytes, &mut scratch).unwrap().to_vec();
    for i in 0..body.len() {
        for bit in 0..8 {
            let mut b = body.clone();
            b[i] ^= 1 << bit;
            assert_eq!(Request::decode(&b), Err(DecodeError::BadCrc));
        }
    }
}

/// Re-frames raw `kind ‖ payload` with a correct CRC (to test the layers above the CRC).
fn body_with_crc(kind: u8, payload: &[u8]) -> StdVec<u8> {
    let mut b = std::vec![kind];
    b.extend_from_slice(payload);
    let c = CRC.checksum(&b);
    b.extend_from_slice(&c.to_le_bytes());
    b
}

#[test]
fn typed_errors_above_the_crc() {
    assert_eq!(
        Request::decode(&body_with_crc(0x42, &[])),
        Err(DecodeError::UnknownKind(0x42))
    );
    // A response kind is not a request.
    assert_eq!(
        Request::decode(&body_with_crc(kind::READY, &[])),
        Err(DecodeError::UnknownKind(kind::READY))
    );
    assert_eq!(
        Request::decode(&body_with_crc(kind::STATS, &[1])),
        Err(DecodeError::TrailingBytes)
    );
    assert_eq!(
        Request::decode(&body_with_crc(kind::SHUTDOWN, &[])),
        Err(DecodeError::Truncated)
    );
    assert_eq!(Request::decode(&[1, 2, 3]), Err(DecodeError::Truncated));
    // An action index out of range is rejected (by `Action`'s checked deserialisation).
    assert!(matches!(
        Response::decode(&body_with_crc(kind::ACTION, &[0, 0, 7, 1])),
        Err(DecodeError::Refused | DecodeError::Invalid)
    ));
    assert!(Response::decode(&body_with_crc(kind::ACTION, &[0, 0, 2, 1])).is_ok());
    // More detections than capacity: a length prefix beyond MAX_TEAM_DETECTIONS.
    let mut p = std::vec![1u8]; // step
    p.extend_from_slice(&[0xC1, 0x02]); // varint 321
    p.extend(std::iter::repeat_n(0u8, 321 * 17)); // 321 zero detections
    assert_eq!(
        Request::decode(&body_with_crc(kind::BELIEF, &p)),
        Err(DecodeError::Refused)
    );
    // A message with more detections than capacity inside an Act: step 1, one message
    // (robot 0, step 1, h_ego zeros), then a count of MAX_HUMANS + 1 zero detections.
    let mut p = std::vec![1u8, 1, 0, 1];
    p.extend(std::iter::repeat_n(0u8, HIDDEN));
    p.push(crate::config::MAX_HUMANS as u8 + 1);
    p.extend(std::iter::repeat_n(
        0u8,
        5 * (crate::config::MAX_HUMANS + 1),
    ));
    assert_eq!(
        Request::decode(&body_with_crc(kind::ACT, &p)),
        Err(DecodeError::Refused)
    );
    // One fewer is a valid Act (the count is the only difference).
    let mut ok = std::vec![1u8, 1, 0, 1];
    ok.extend(std::iter::repeat_n(0u8, HIDDEN));
    ok.push(crate::config::MAX_HUMANS as u8);
    ok.extend(std::iter::repeat_n(0u8, 5 * crate::config::MAX_HUMANS));
    assert!(matches!(
        Request::decode(&body_with_crc(kind::ACT, &ok)),
        Ok(Request::Act(a)) if a.messages[0].detections.len() == crate::config::MAX_HUMANS
    ));
}

#[test]
fn largest_messages_fit() {
    let big_det = Detection {
        id: u16::MAX,
        x: f32::MAX,
        y: f32::MIN,
        heading: f32::MAX,
        speed: f32::MAX,
    };
    let mut b = BeliefStep {
        step: u32::MAX,
        detections: Vec::new(),
    };
    while b.detections.push(big_det).is_ok() {}
    let mut f = frame();
    f.step = u32::MAX;
    while f.detections.push(big_det).is_ok() {}
    let mut act = Act {
        step: u32::MAX,
        messages: Vec::new(),
    };
    let mut worst = Message {
        robot: u8::MAX,
        step: u32::MAX,
        h_ego: [crate::q::Q15::MIN; HIDDEN],
        detections: Vec::new(),
    };
    while worst
        .detections
        .push(crate::message::WireDetection {
            id: u16::MAX,
            x_mm: i32::MIN,
            y_mm: i32::MIN,
            heading: u16::MAX,
            speed_mm_s: u16::MAX,
        })
        .is_ok()
    {}
    while act.messages.push(worst.clone()).is_ok() {}
    // The bound from the types is the worst Act's body exactly.
    let mut tmp = [0u8; MAX_BODY];
    assert_eq!(
        1 + postcard::to_slice(&act, &mut tmp).unwrap().len() + 4,
        MAX_BODY
    );
    let mut chunk = match samples().pop() {
        Some(Request::Shield(c)) => c,
        _ => unreachable!("the last sample is a shield chunk"),
    };
    chunk.offset = u32::MAX;
    chunk.bits.clear();
    while chunk.bits.push(0xFF).is_ok() {}
    assert!(enc_req(&Request::Shield(chunk)).len() <= MAX_FRAME);
    let mut reset = golden::GoldenEpisode::new(1).reset(0);
    reset.initial.clear();
    while reset.initial.push([f32::MAX; 2]).is_ok() {}
    while reset.rects.push(ZoneRect::default()).is_ok() {}
    let mut scratch = [0u8; MAX_FRAME];
    for r in [
        Request::Belief(b),
        Request::Observe(f),
        Request::Act(act),
        Request::Reset(reset),
    ] {
        let bytes = enc_req(&r);
        assert!(bytes.len() <= MAX_FRAME);
        assert_eq!(Request::decode_frame(&bytes, &mut scratch).unwrap(), r);
    }
    let mut est = BeliefEstimates {
        step: u32::MAX,
        rewards: StepReward::default(),
        positions: Vec::new(),
        last_seen: Vec::new(),
        occupancy: Vec::new(),
        flow: Vec::new(),
    };
    while est.positions.push([f32::MAX; 2]).is_ok() {}
    while est.last_seen.push(NEVER).is_ok() {}
    while est.occupancy.push(u16::MAX).is_ok() {}
    while est.flow.push(u16::MAX).is_ok() {}
    let bytes = enc_resp(&Response::BeliefEstimates(est));
    assert!(bytes.len() <= MAX_FRAME);
}

#[test]
fn small_buffer_is_an_error() {
    let mut out = [0u8; 32];
    assert_eq!(samples()[0].encode(&mut out), Err(EncodeError::BufferFull));
    assert!(Request::Stats.encode(&mut out).is_ok());
}

#[test]
fn encoding_is_stable() {
    // Golden bytes (CRC cross-checked with zlib.crc32(b"\x05")): changing the format must be deliberate (bump PROTOCOL_VERSION).
    assert_eq!(
        enc_req(&Request::Stats),
        [0x06, 0x05, 0x02, 0x1b, 0x68, 0xa2, 0x00]
    );
    let mut ep = golden::GoldenEpisode::new(7);
    let _ = ep.reset(0);
    let c = CRC.checksum(&enc_req(&Request::Belief(ep.next_step())));
    assert_ne!(c, 0);
}

#[test]
fn node_rejects_bad_input_and_keeps_state() {
    let mut node = Node::new(NoPolicy);
    let mut ep = golden::GoldenEpisode::new(3);
    let step = ep.next_step();
    // Before a reset.
    assert!(matches!(
        node.handle(&Request::Belief(step.clone())),
        Response::Error(ErrorReply {
            class: ErrorClass::NotReset,
            ..
        })
    ));
    let mut bad = ep.reset(0);
    bad.version = 9;
    assert!(matches!(
        node.handle(&Request::Reset(bad)),
        Response::Error(ErrorReply {
            class: ErrorClass::Reset,
            detail: 0x0001_0009
        })
    ));
    assert!(node.episode().is_none());
    assert!(matches!(
        node.handle(&Request::Reset(ep.reset(0))),
        Response::Ready(Ready {
            humans: 20,
            bins: 8,
            policy: false,
            ..
        })
    ));
    let before = node.episode().cloned();
    let reject = |node: &mut Node, mut s: BeliefStep, f: &dyn Fn(&mut Detection)| {
        f(&mut s.detections[0]);
        node.handle(&Request::Belief(s))
    };
    let cases: [(&dyn Fn(&mut Detection), ErrorClass, u32); 5] = [
        (&|d| d.x = f32::NAN, ErrorClass::Frame, 0x0001_0000),
        (&|d| d.y = f32::INFINITY, ErrorClass::Frame, 0x0001_0000),
        (&|d| d.x = 500.0, ErrorClass::Frame, 0x0007_0000),
        (&|d| d.speed = 99.0, ErrorClass::Frame, 0x0008_0000),
        (&|d| d.id = 20, ErrorClass::Frame, 0x0009_0014),
    ];
    for (f, class, detail) in cases {
        let r = reject(&mut node, step.clone(), f);
        assert_eq!(r, Response::Error(ErrorReply { class, detail }));
        assert_eq!(node.episode().cloned(), before);
    }
    // A bad reset keeps the running episode.
    let mut bad = ep.reset(0);
    bad.initial.pop();
    assert!(matches!(
        node.handle(&Request::Reset(bad)),
        Response::Error(ErrorReply {
            class: ErrorClass::Reset,
            detail: 0x0006_0013
        })
    ));
    assert_eq!(node.episode().cloned(), before);
    // The policy slot is empty.
    let mut f = frame();
    f.robot = 0;
    f.detections.clear();
    assert_eq!(
        node.handle(&Request::Observe(f.clone())),
        Response::Error(ErrorReply {
            class: ErrorClass::NoPolicy,
            detail: 0
        })
    );
    f.robot = 1;
    assert_eq!(
        node.handle(&Request::Observe(f)),
        Response::Error(ErrorReply {
            class: ErrorClass::Team,
            detail: 0x0001_0001
        })
    );
    let act = Act {
        step: 1,
        messages: Vec::new(),
    };
    assert_eq!(
        node.handle(&Request::Act(act)),
        Response::Error(ErrorReply {
            class: ErrorClass::Team,
            detail: 0x0002_0000
        })
    );
    // A good step after all that: the belief matches a belief driven directly.
    let mut direct = before.unwrap().belief;
    let r = direct.update(step.step, &step.detections).unwrap();
    assert_eq!(
        node.handle(&Request::Belief(step.clone())),
        Response::BeliefEstimates(BeliefEstimates::of(&direct, step.step, r))
    );
    // Garbage bytes are a decode error and count as dropped.
    let resp = node.handle_body(Err(DecodeError::BadCrc));
    assert!(matches!(
        resp,
        Response::Error(ErrorReply {
            class: ErrorClass::Decode,
            ..
        })
    ));
    let s = node.stats();
    assert_eq!((s.dropped, s.errors), (1, 12));
}

#[test]
fn demo_episode_is_deterministic_and_valid() {
    let limits = golden::GoldenEpisode::limits();
    let mut a = golden::GoldenEpisode::new(11);
    let mut b = golden::GoldenEpisode::new(11);
    for _ in 0..50 {
        let s = a.next_step();
        assert_eq!(s, b.next_step());
        assert!(!s.detections.is_empty());
        for (i, d) in s.detections.iter().enumerate() {
            d.validate(&limits, i as u8).unwrap();
        }
    }
}

#[test]
fn golden_episode_digest() {
    let d = golden::episode_digest(golden::GOLDEN_SEED, golden::GOLDEN_STEPS);
    assert_eq!(d, golden::GOLDEN_DIGEST, "digest is {d:#010x}");
}
