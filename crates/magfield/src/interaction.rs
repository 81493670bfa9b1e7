//! Magnet-magnet force and torque (robot-robot interaction).

use magnav_core::{FieldError, Vec3};

use crate::actuation::{Wrench, ZERO_SAMPLE};
use crate::dipole::dipole_field;
use crate::magnet::{Magnet, MagnetPose};

/// One magnet in an interaction: its body, pose and current world magnetisation (A/m), which
/// the caller gets from [`Magnet::magnetization_world`] (a soft magnet's depends on the field).
#[derive(Debug, Clone, Copy)]
pub struct MagnetState<'a> {
    /// The magnet.
    pub magnet: &'a Magnet,
    /// Its pose.
    pub pose: MagnetPose,
    /// Its magnetisation, world frame, A/m.
    pub magnetization_world: Vec3,
}

/// Force and torque (about the target's centroid) that `source` exerts on `target`.
///
/// The source acts through the dipole fields of its quadrature nodes (one dipole V M at the
/// centroid for a point dipole; sub-dipoles w_k V M for a cuboid), and the target integrates
/// (M.grad) B and M x B over its own nodes. Two point dipoles reduce to the closed form
/// [`crate::dipole_dipole_force`].
///
/// # Errors
/// [`FieldError::InvalidGeometry`] when a target node coincides with a source node (overlapping
/// magnets), [`FieldError::NonFinite`] for non-finite input.
pub fn magnet_interaction(
    source: &MagnetState<'_>,
    target: &MagnetState<'_>,
) -> Result<Wrench, FieldError> {
    let sources: Vec<(Vec3, Vec3)> = source
        .magnet
        .world_nodes(&source.pose)?
        .map(|(p, _, vol)| (p, source.magnetization_world * vol))
        .collect();
    let mut w = Wrench::default();
    for (p_node, offset, vol) in target.magnet.world_nodes(&target.pose)? {
        let mut s = ZERO_SAMPLE;
        for &(p_src, moment) in &sources {
            s = s.add(&dipole_field(moment, p_node - p_src)?);
        }
        let m = target.magnetization_world * vol;
        let f = s.grad * m;
        w.force_world_n += f;
        w.torque_world_nm += m.cross(s.b) + offset.cross(f);
    }
    Ok(w)
}
