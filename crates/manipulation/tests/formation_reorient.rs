//! The re-orientation at a turn, driven tick by tick with chosen robot positions: the back-off
//! and the pusher that loses its face.

mod common;

use magnav_core::{Pose2, Vec2};
use manipulation::formation::Phase;
use manipulation::{FormationController, FormationPlan, FormationUpdate};

/// A controller pushing the first segment, its robots at their pre-contact slots.
fn pushing() -> Result<(FormationController, Vec<Vec2>), Box<dyn std::error::Error>> {
    let arena = common::arena()?;
    let start = Pose2::new(arena.start, 0.0);
    let plan = FormationPlan::new(
        &arena.grid,
        &arena.obstacles,
        &arena.object.shape,
        start,
        arena.goal,
        arena.config,
    )?;
    let pre: Vec<Vec2> = plan
        .slots(&start, 0)?
        .iter()
        .map(|s| s.pre_contact_world)
        .collect();
    let mut c = FormationController::new(plan);
    let u = c.update(&start, &pre)?;
    assert_eq!(u.phase, Phase::Push);
    Ok((c, pre))
}

/// Regression (fig9 seed 2): the back-off at a turn waited until every robot was within the
/// arrival tolerance of its point at the same tick; robots hunting about their points by more
/// than that kept the formation there for 13 s. Each robot's arrival now counts once.
#[test]
fn regression_the_back_off_ends_when_each_robot_has_arrived_once()
-> Result<(), Box<dyn std::error::Error>> {
    let (mut c, _) = pushing()?;
    let seg = c.plan().segments()[0];
    // The object at the end of the first segment: the formation backs off.
    let end = Pose2::new(seg.to, 0.0);
    let touching: Vec<Vec2> = c
        .plan()
        .slots(&end, 0)?
        .iter()
        .map(|s| s.touching_world)
        .collect();
    let u = c.update(&end, &touching)?;
    assert_eq!(u.phase, Phase::Reorient);
    let points = u.references.clone();
    let away = |p: Vec2| p + Vec2::new(0.0, 100e-6);
    // Robot 0 arrives, then drifts off while the others arrive.
    let u = c.update(&end, &[points[0], away(points[1]), away(points[2])])?;
    assert_eq!(u.references, points, "still backing off");
    let u: FormationUpdate = c.update(&end, &[away(points[0]), points[1], points[2]])?;
    // Moving: one robot's reference leaves its back-off point.
    assert!(
        u.references
            .iter()
            .zip(&points)
            .any(|(r, p)| (*r - *p).length() > 1e-9),
        "{:?} vs {points:?}",
        u.references
    );
    Ok(())
}

/// Regression (fig9 seed 2): a pusher carried round the object's corner pressed on the side face
/// and turned the object by 7 deg. It now goes straight back, then across to
/// its slot, while the others stop pressing; then the push resumes.
#[test]
fn regression_a_pusher_carried_round_the_corner_comes_back_while_the_others_hold()
-> Result<(), Box<dyn std::error::Error>> {
    let (mut c, _) = pushing()?;
    let pose = Pose2::new(c.plan().segments()[0].from, 0.0);
    let slots = c.plan().slots(&pose, 0)?;
    let dir = c.plan().segments()[0].dir;
    let mut robots: Vec<Vec2> = slots.iter().map(|s| s.touching_world).collect();
    let normal = c.update(&pose, &robots)?;
    assert!(normal.regaining.iter().all(|r| !r));
    // Robot 0 is thrown 0.4 mm forward and 0.3 mm sideways of its slot: past the face.
    let k = c.assignment()[0];
    let half = c.plan().config().robot_half_extent_m;
    robots[0] = slots[k].touching_world + dir * (half + 0.4e-3) + dir.perp() * 0.3e-3;
    let u = c.update(&pose, &robots)?;
    assert_eq!(u.regaining, vec![true, false, false]);
    // Straight back along the push direction ...
    let back = u.references[0] - robots[0];
    assert!(
        back.dot(dir) < 0.0 && back.perp_dot(dir).abs() < 1e-12,
        "{back:?}"
    );
    // ... while the others hold at the face without pressing (their push references lie
    // inside it).
    for i in 1..3 {
        let s = slots[c.assignment()[i]];
        assert!((u.references[i] - s.touching_world).length() < 1e-12);
        assert!((normal.references[i] - s.touching_world).dot(dir) > 0.0);
    }
    // Back on the pre-contact line, then at the pre-contact point: pushing again.
    robots[0] = u.references[0];
    let u = c.update(&pose, &robots)?;
    assert_eq!(u.references[0], slots[k].pre_contact_world);
    robots[0] = slots[k].pre_contact_world;
    let u = c.update(&pose, &robots)?;
    assert_eq!(u.regaining, vec![false, false, false]);
    assert_eq!(u.phase, Phase::Push);
    Ok(())
}
