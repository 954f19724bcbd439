//! Writes the checked-in seed corpora under `fuzz/corpus/<target>/`. Deterministic: rerun after
//! a format change and commit the result.
//!
//!     cd fuzz && cargo +nightly run --example gen_corpus
use cisense_runtime::action::{DEFAULT_SPEEDS, DEFAULT_TURNS};
use cisense_runtime::config::{HIDDEN, LIDAR_RAYS};
use cisense_runtime::message::wire_detections;
use cisense_runtime::q::Q15;
use cisense_runtime::shield::{Kinematics, Shield, WallMap};
use cisense_runtime::wire::node::Node;
use cisense_runtime::wire::{golden, Act, Request, Response, ShieldChunk, MAX_FRAME};
use cisense_runtime::{Action, Detection, Frame, Message};
use std::fs;
use std::path::Path;

fn write(target: &str, name: &str, bytes: &[u8]) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("corpus")
        .join(target);
    fs::create_dir_all(&dir).expect("mkdir");
    fs::write(dir.join(name), bytes).expect("write seed");
}

fn frame(n: u16) -> Frame {
    let mut f = Frame {
        robot: 1,
        step: 5,
        x: 10.0,
        y: 20.0,
        heading: 1.0,
        speed: 1.5,
        lidar: [3.0; LIDAR_RAYS],
        ..Frame::default()
    };
    for id in 0..n {
        let _ = f.detections.push(Detection {
            id,
            x: 12.0 + f32::from(id),
            y: 21.0,
            heading: 0.5,
            speed: 1.2,
        });
    }
    f
}

fn main() {
    let mut buf = [0u8; MAX_FRAME];
    // frame_decode: valid frames, and one with NaN / out-of-range values.
    for (i, f) in [frame(0), frame(1), frame(5)].iter().enumerate() {
        write(
            "frame_decode",
            &format!("frame-{i}"),
            postcard::to_slice(f, &mut buf).unwrap(),
        );
    }
    let mut bad = frame(2);
    bad.x = f32::NAN;
    bad.speed = 9.0;
    bad.detections[1].id = 0;
    write(
        "frame_decode",
        "frame-bad",
        postcard::to_slice(&bad, &mut buf).unwrap(),
    );

    // message_decode: messages and actions.
    let mut m = Message {
        robot: 3,
        step: 77,
        h_ego: [Q15::ZERO; HIDDEN],
        ..Message::default()
    };
    write(
        "message_decode",
        "message-zero",
        postcard::to_slice(&m, &mut buf).unwrap(),
    );
    for (i, h) in m.h_ego.iter_mut().enumerate() {
        *h = Q15::from_bits((i as i16 - 32) * 1000);
    }
    write(
        "message_decode",
        "message-ramp",
        postcard::to_slice(&m, &mut buf).unwrap(),
    );
    m.detections = wire_detections(&frame(5).detections);
    write(
        "message_decode",
        "message-detections",
        postcard::to_slice(&m, &mut buf).unwrap(),
    );
    let a = Action::new(2, 0).unwrap();
    write(
        "message_decode",
        "action",
        postcard::to_slice(&a, &mut buf).unwrap(),
    );

    // wire_decode: a short conversation, and single frames of each kind.
    let mut ep = golden::GoldenEpisode::new(3);
    let mut conv = Vec::new();
    let reset = Request::Reset(ep.reset(0));
    conv.extend_from_slice(reset.encode(&mut buf).unwrap());
    write("wire_decode", "reset", reset.encode(&mut buf).unwrap());
    for t in 0..3 {
        let s = Request::Belief(ep.next_step());
        conv.extend_from_slice(s.encode(&mut buf).unwrap());
        if t == 0 {
            write("wire_decode", "belief", s.encode(&mut buf).unwrap());
        }
    }
    let obs = Request::Observe(frame(2));
    conv.extend_from_slice(obs.encode(&mut buf).unwrap());
    let mut act = Act {
        step: 5,
        messages: Default::default(),
    };
    for r in 0..golden::ROBOTS {
        let _ = act.messages.push(Message {
            robot: r,
            step: 5,
            h_ego: [Q15::from_bits(7); HIDDEN],
            detections: wire_detections(&frame(u16::from(r)).detections),
        });
    }
    let act = Request::Act(act);
    conv.extend_from_slice(act.encode(&mut buf).unwrap());
    conv.extend_from_slice(Request::Stats.encode(&mut buf).unwrap());
    conv.extend_from_slice(Request::Shutdown(0).encode(&mut buf).unwrap());
    write("wire_decode", "conversation", &conv);
    write("wire_decode", "observe", obs.encode(&mut buf).unwrap());
    // A wall-shield chunk (a 64 × 32-cell map with a wall column, the default kinematics),
    // then a reset: the map outlives it.
    let mut map: WallMap = WallMap::new(64, 32, 0.25).unwrap();
    for iy in 0..32 {
        map.set_wall(40, iy).unwrap();
    }
    let kin = Kinematics::new(1.0, DEFAULT_SPEEDS, DEFAULT_TURNS, 2.0, 1.0, 0.3).unwrap();
    let shield = Shield { map, kin };
    let mut sconv = Vec::new();
    for c in ShieldChunk::split(&shield) {
        sconv.extend_from_slice(Request::Shield(c).encode(&mut buf).unwrap());
    }
    write("wire_decode", "shield", &sconv);
    sconv.extend_from_slice(reset.encode(&mut buf).unwrap());
    sconv.extend_from_slice(obs.encode(&mut buf).unwrap());
    write("wire_decode", "shield-conversation", &sconv);
    write("wire_decode", "act", act.encode(&mut buf).unwrap());
    let mut node = Node::default();
    let mut ep = golden::GoldenEpisode::new(4);
    let _ = node.handle(&Request::Reset(ep.reset(0)));
    let est: Response = node.handle(&Request::Belief(ep.next_step()));
    write(
        "wire_decode",
        "response-estimates",
        est.encode(&mut buf).unwrap(),
    );

    // belief_update: the golden episode's detections in the target's 18-byte layout, two steps.
    let mut ep = golden::GoldenEpisode::new(5);
    let mut raw = Vec::new();
    for _ in 0..2 {
        for d in ep.next_step().detections.iter().take(12) {
            raw.extend_from_slice(&d.id.to_le_bytes());
            for v in [d.x, d.y, d.heading, d.speed] {
                raw.extend_from_slice(&v.to_le_bytes());
            }
        }
        raw.extend_from_slice(&[0xFF; 18]);
    }
    write("belief_update", "demo-steps", &raw);
    let mut nan = raw[..18].to_vec();
    nan[2..6].copy_from_slice(&f32::NAN.to_le_bytes());
    write("belief_update", "nan", &nan);

    // message_fuse: team size, step, then the team's messages (the golden episode's
    // detections split over three robots, arriving out of order), and a hostile variant.
    let mut ep = golden::GoldenEpisode::new(6);
    let dets = ep.next_step().detections;
    let mut good = std::vec![3u8, 1];
    let mut hostile = std::vec![3u8, 1];
    for r in [2u8, 0, 1] {
        let mine: Vec<Detection> = dets
            .iter()
            .skip(usize::from(r))
            .step_by(3)
            .copied()
            .collect();
        let mut m = Message {
            robot: r,
            step: 1,
            detections: wire_detections(&mine),
            ..Message::default()
        };
        good.extend_from_slice(postcard::to_slice(&m, &mut buf).unwrap());
        if let Some(d) = m.detections.first_mut() {
            d.id = 999;
            d.x_mm = i32::MIN;
        }
        m.robot = r % 2;
        hostile.extend_from_slice(postcard::to_slice(&m, &mut buf).unwrap());
    }
    write("message_fuse", "team-of-three", &good);
    write("message_fuse", "hostile", &hostile);

    // scenario_parse: the shipped scenario and a small variant.
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let default = fs::read_to_string(root.join("scenarios/default.toml")).expect("default.toml");
    write("scenario_parse", "default.toml", default.as_bytes());
    write(
        "scenario_parse",
        "partial.toml",
        b"seed = 7\n[map]\nwidth = 40.0\n",
    );
    println!("corpora written under fuzz/corpus/");
}
