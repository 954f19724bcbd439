//! Test module: compiled only under #[cfg(test)] (declared so in `belief/mod.rs`).
//! [`TeamBelief::fuse`]: the team's messages in robot-id order through the one update rule.
use super::*;
use crate::message::{on_wire_grid, WireDetection};
use crate::zone::tests::fixture;
use proptest::prelude::*;
use std::vec::Vec as StdVec;

fn belief() -> TeamBelief<4, 4> {
    let zones = ZoneMap::new(fixture().zones(), fixture().rects()).unwrap();
    TeamBelief::new(
        BeliefConfig::default(),
        zones,
        &[[1.0, 1.0], [25.0, 5.0], [17.0, 5.0], [5.0, 5.0]],
    )
    .unwrap()
}

fn wire(id: u16, x: f32, y: f32) -> WireDetection {
    WireDetection::from(&Detection {
        id,
        x,
        y,
        heading: 1.0,
        speed: 0.7,
    })
}

fn msg(robot: u8, step: u32, dets: &[WireDetection]) -> Message {
    let mut m = Message {
        robot,
        step,
        ..Message::default()
    };
    for d in dets {
        m.detections.push(*d).unwrap();
    }
    m
}

/// Three robots, two of which see human 2 (averaged), one sees nothing.
fn team(step: u32) -> StdVec<Message> {
    std::vec![
        msg(0, step, &[wire(0, 4.0, 5.0), wire(2, 21.0, 5.0)]),
        msg(1, step, &[]),
        msg(2, step, &[wire(2, 23.0, 5.25), wire(3, 6.125, 5.5)]),
    ]
}

/// Fusing the messages equals updating with their detections in robot order, decoded: the
/// same rule, the same bits, the same rewards.
#[test]
fn fuse_is_update_in_robot_order() {
    let msgs = team(1);
    let mut a = belief();
    let mut b = belief();
    let ra = a.fuse(1, 3, &msgs).unwrap();
    let dets: StdVec<Detection> = msgs
        .iter()
        .flat_map(|m| m.detections.iter().map(Detection::from))
        .collect();
    let rb = b.update(1, &dets).unwrap();
    assert_eq!(a, b);
    assert_eq!(ra, rb);
    // Hand-worked: human 2 at the mean of 21 and 23 (x) and of 5 and 5.25 (y).
    assert_eq!(a.positions()[2], [22.0, 5.125]);
    assert_eq!(a.last_seen(), &[1, NEVER, 1, 1]);
    assert!(ra.tracking > 0.0);
}

/// What the simulator emits (already on the grid) fuses to the same bits through a message.
#[test]
fn on_grid_detections_survive_the_message() {
    let d = on_wire_grid(&Detection {
        id: 1,
        x: 21.123_456,
        y: 7.654_321,
        heading: 5.5,
        speed: 1.1,
    });
    let mut host = belief();
    let mut robot = belief();
    host.update(3, &[d]).unwrap();
    robot
        .fuse(3, 1, &[msg(0, 3, &[WireDetection::from(&d)])])
        .unwrap();
    assert_eq!(
        host.positions()[1][0].to_bits(),
        robot.positions()[1][0].to_bits()
    );
    assert_eq!(host, robot);
}

#[test]
fn each_bad_input_is_rejected_and_the_belief_unchanged() {
    let mut b = belief();
    b.fuse(0, 3, &team(0)).unwrap();
    let before = b.clone();
    let cases: StdVec<(StdVec<Message>, BeliefError)> = std::vec![
        // A sender not below the team size.
        (
            std::vec![msg(0, 1, &[wire(0, 1.0, 1.0)]), msg(3, 1, &[])],
            BeliefError::RobotIndex(3),
        ),
        // Two messages from one robot.
        (
            std::vec![msg(1, 1, &[wire(0, 1.0, 1.0)]), msg(1, 1, &[])],
            BeliefError::DuplicateRobot(1),
        ),
        // A message of another step.
        (
            std::vec![msg(0, 1, &[wire(0, 1.0, 1.0)]), msg(2, 2, &[])],
            BeliefError::WrongStep { robot: 2, step: 2 },
        ),
        // A human id not below the number of humans.
        (
            std::vec![
                msg(0, 1, &[wire(0, 1.0, 1.0)]),
                msg(1, 1, &[wire(4, 1.0, 1.0)])
            ],
            BeliefError::UnknownId(4),
        ),
        // A decoded position beyond MAX_COORD (the wire's i32 mm reach ±2 147 km); the index
        // counts over the team's detections in robot order (robot 1's comes second).
        (
            std::vec![
                msg(2, 1, &[wire(0, 1.0, 1.0)]),
                msg(
                    1,
                    1,
                    &[WireDetection {
                        x_mm: i32::MAX,
                        ..wire(1, 1.0, 1.0)
                    }]
                ),
            ],
            BeliefError::OutOfRange(0),
        ),
    ];
    for (msgs, want) in cases {
        assert_eq!(b.check_messages(1, 3, &msgs), Err(want));
        assert_eq!(b.fuse(1, 3, &msgs), Err(want));
        assert_eq!(b, before, "{want:?} changed the belief");
    }
    // NaN cannot reach the belief through a message: the wire holds integers, and a NaN
    // detection is quantised to 0 before it is sent.
    let nan = WireDetection::from(&Detection {
        id: 0,
        x: f32::NAN,
        y: f32::NAN,
        heading: f32::NAN,
        speed: f32::NAN,
    });
    assert_eq!((nan.x_mm, nan.y_mm), (0, 0));
}

proptest! {
    /// Every robot that receives the team's messages, in whatever order they arrive, holds
    /// the same belief bit for bit and computes the same rewards.
    #[test]
    fn fusion_is_identical_across_arrival_orders(
        dets in proptest::collection::vec(
            (0u8..5, 0u16..4, -2_000i32..32_000, -2_000i32..14_000), 0..24),
        order in Just((0u8..5).collect::<StdVec<u8>>()).prop_shuffle(),
        steps in 1u32..4,
    ) {
        let mut reference = belief();
        let mut permuted = belief();
        for step in 0..steps {
            let mut msgs: StdVec<Message> = (0..5).map(|r| msg(r, step, &[])).collect();
            for (r, id, x, y) in &dets {
                let m = &mut msgs[usize::from(*r)];
                let _ = m.detections.push(WireDetection {
                    id: *id,
                    x_mm: x + step as i32 * 100,
                    y_mm: *y,
                    heading: 0,
                    speed_mm_s: 0,
                });
            }
            let shuffled: StdVec<Message> =
                order.iter().map(|r| msgs[usize::from(*r)].clone()).collect();
            let ra = reference.fuse(step, 5, &msgs).unwrap();
            let rb = permuted.fuse(step, 5, &shuffled).unwrap();
            prop_assert_eq!(ra.tracking.to_bits(), rb.tracking.to_bits());
            prop_assert_eq!(ra, rb);
            for (p, q) in reference.positions().iter().zip(permuted.positions()) {
                prop_assert_eq!(p[0].to_bits(), q[0].to_bits());
                prop_assert_eq!(p[1].to_bits(), q[1].to_bits());
            }
            prop_assert_eq!(&reference, &permuted);
        }
    }
}
