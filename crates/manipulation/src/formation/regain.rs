//! A pusher that has lost the pushed face finds its way back behind it.
//!
//! Contacts are frictionless, so nothing but its own controller holds a pusher laterally on the
//! face, and a throw (a tick of currents allocated at the estimated pose that push elsewhere at
//! the true one) can carry an outer pusher, flush with the object's edge, round the corner. Its
//! pushing reference then lies inside the object on the far side of that corner: it presses on
//! the side face, drives the object sideways and turns it (fig9 seed 2: 7 deg in 1 s, then 1.7 mm
//! off the route). The way back is straight back along the push direction to the pre-contact
//! line, then across to the slot's pre-contact point, then the push resumes.

use magnav_core::Vec2;

use crate::formation::Slot;

/// Where a pusher is on its way back.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Regain {
    /// Straight back along the push direction to the pre-contact line.
    Back,
    /// Along the pre-contact line to the slot's pre-contact point.
    Across,
}

/// The pusher's reference while it regains its face, or `None` while it is behind the face
/// (it pushes normally). `robot` is its position, `dir` the push direction, `half_m` a robot's
/// half extent (a centre that far ahead of touching the face has left it), `tol_m` the
/// arrival tolerance.
pub(crate) fn regain_reference(
    state: &mut Option<Regain>,
    robot: Vec2,
    slot: &Slot,
    dir: Vec2,
    half_m: f64,
    tol_m: f64,
) -> Option<Vec2> {
    let along = robot.dot(dir);
    let touching = slot.touching_world.dot(dir);
    let pre = slot.pre_contact_world.dot(dir);
    if along > touching + half_m {
        *state = Some(Regain::Back);
    }
    match *state {
        None => None,
        Some(Regain::Back) => {
            if along <= pre + tol_m {
                *state = Some(Regain::Across);
                Some(slot.pre_contact_world)
            } else {
                Some(robot + dir * (pre - along))
            }
        }
        Some(Regain::Across) => {
            if (robot - slot.pre_contact_world).length() <= tol_m {
                *state = None;
                None
            } else {
                Some(slot.pre_contact_world)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn slot() -> Slot {
        // Pushing +x on a face at x = 0; robot half extent 0.15, standoff 0.1.
        Slot {
            lateral_m: 1.0,
            contact_world: Vec2::new(0.0, 1.0),
            touching_world: Vec2::new(-0.15, 1.0),
            pre_contact_world: Vec2::new(-0.25, 1.0),
        }
    }

    #[test]
    fn a_pusher_round_the_corner_goes_straight_back_then_across_then_pushes() {
        let s = slot();
        let mut state = None;
        // Pressing on the face: pushes normally.
        assert_eq!(
            regain_reference(&mut state, Vec2::new(-0.14, 1.0), &s, Vec2::X, 0.15, 0.01),
            None
        );
        // Thrown round the corner onto the side face (centre ahead of the face).
        let r = regain_reference(&mut state, Vec2::new(0.2, 1.3), &s, Vec2::X, 0.15, 0.01);
        assert_eq!(state, Some(Regain::Back));
        let r = r.unwrap_or_default();
        assert!((r - Vec2::new(-0.25, 1.3)).length() < 1e-12, "{r:?}");
        // Half-way back it still goes straight back, although it is no longer ahead of the face.
        let r = regain_reference(&mut state, Vec2::new(-0.1, 1.3), &s, Vec2::X, 0.15, 0.01);
        assert!((r.unwrap_or_default() - Vec2::new(-0.25, 1.3)).length() < 1e-12);
        // On the pre-contact line: across to the slot.
        let r = regain_reference(&mut state, Vec2::new(-0.25, 1.3), &s, Vec2::X, 0.15, 0.01);
        assert_eq!(state, Some(Regain::Across));
        assert_eq!(r, Some(s.pre_contact_world));
        let r = regain_reference(&mut state, Vec2::new(-0.25, 1.1), &s, Vec2::X, 0.15, 0.01);
        assert_eq!(r, Some(s.pre_contact_world));
        // At the pre-contact point: the push resumes.
        assert_eq!(
            regain_reference(&mut state, Vec2::new(-0.25, 1.005), &s, Vec2::X, 0.15, 0.01),
            None
        );
        assert_eq!(state, None);
    }
}
