//! Which light slices a scene needs: "model only what a scene requires". Given points on the
//! surfaces that use a material (position and tangent frame) and the scene's lights, the light
//! direction in each point's frame selects light slices through the layout's weights; their union
//! (with the summed weights as priority) is what must be resident. The weights are those the GPU
//! reads, from the light axis's lookup map ([`crate::angular_map`]).
//!
//! A plane under one directional light has one local light direction: at most 3 slices (4 on a
//! uniform grid). A curved object sees a different local direction at every point.
//!
//! Several materials share one GPU budget ([`share_budget`]): what each needs first, by max-min
//! fairness, then what each could keep beyond it (every light slice, a cache), the same way.

use crate::angular_map::AngularMap;
use crate::direction::Dir;
use crate::frame::TangentFrame;
use crate::light::Emitter;
use glam::Vec3;

/// A point on a surface that uses the material.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceSample {
    /// World position.
    pub position: Vec3,
    /// World tangent frame.
    pub frame: TangentFrame,
}

/// The light slices the samples need under `lights`, looked up in `light_map` (the light axis's
/// map for the angular mode in use; it covers `light_count` directions), with a priority (summed weight over the
/// samples), highest priority first (ties by index). Lights below a point's horizon add nothing.
pub fn required_lights(
    samples: &[SurfaceSample],
    lights: &[Emitter],
    light_map: &AngularMap,
    light_count: usize,
) -> Vec<(u32, f32)> {
    let mut priority = vec![0.0f32; light_count];
    for s in samples {
        for light in lights {
            let towards = match *light {
                Emitter::Directional { direction } => -direction.normalize_or_zero(),
                Emitter::Point { position } | Emitter::Spot { position, .. } => {
                    position - s.position
                }
            };
            let local = Dir::new(s.frame.to_tangent(towards));
            if !local.is_above_horizon() {
                continue;
            }
            for (index, weight) in light_map.lookup(local).weights.iter() {
                if let Some(p) = priority.get_mut(index as usize) {
                    *p += weight;
                }
            }
        }
    }
    let mut needed: Vec<(u32, f32)> = priority
        .into_iter()
        .enumerate()
        .filter(|&(_, p)| p > 0.0)
        .map(|(i, p)| (i as u32, p))
        .collect();
    needed.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    needed
}

/// One material's claim on a shared budget, bytes: what the scene needs of it now, and the most
/// it can use (every light slice; at least `need`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Claim {
    /// The slices the scene needs now.
    pub need: u64,
    /// Every slice (what it keeps beyond `need` saves loading them again later).
    pub most: u64,
}

/// Splits `budget` bytes between `claims`: first their needs by max-min fairness (claims
/// needing less than an equal share of what is left get all they need, the rest share the
/// remainder equally), then what is left over in equal parts towards each claim's `most`
/// (a claim that takes less than its part leaves the rest to the others). The
/// shares never add up to more than `budget`; with one claim the share is
/// `min(budget, most)`. A claim whose share is under its need draws its missing slices with
/// stand-ins (the residency's priority order decides which).
pub fn share_budget(budget: u64, claims: &[Claim]) -> Vec<u64> {
    let mut shares = vec![0u64; claims.len()];
    let mut left = budget;
    for stage in 0..2 {
        let target = |c: &Claim| {
            if stage == 0 {
                c.need
            } else {
                c.most.max(c.need)
            }
        };
        // Water-filling: smallest outstanding claims first.
        let mut order: Vec<usize> = (0..claims.len())
            .filter(|&i| target(&claims[i]) > shares[i])
            .collect();
        order.sort_by_key(|&i| target(&claims[i]) - shares[i]);
        let mut remaining = order.len() as u64;
        for i in order {
            let fair = left / remaining.max(1);
            let give = (target(&claims[i]) - shares[i]).min(fair);
            shares[i] += give;
            left -= give;
            remaining -= 1;
        }
    }
    shares
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::angular_map::{AxisMaps, MapSpec};
    use crate::layout::{Layout, LayoutSpec};
    use crate::sampler::AngularMode;

    fn utia_maps() -> AxisMaps {
        AxisMaps::bake(
            &Layout::new(LayoutSpec::Utia81).unwrap(),
            MapSpec::default(),
        )
    }

    #[test]
    fn a_plane_under_one_directional_light_needs_at_most_three_slices() {
        let utia = utia_maps();
        let plane: Vec<SurfaceSample> = (0..100)
            .map(|i| SurfaceSample {
                position: Vec3::new(i as f32, 0.0, 0.0),
                frame: TangentFrame::IDENTITY,
            })
            .collect();
        let light = [Emitter::Directional {
            direction: -Vec3::new(0.3, 0.2, 0.9).normalize(),
        }];
        let needed = required_lights(&plane, &light, utia.get(AngularMode::Interpolated), 81);
        assert!(!needed.is_empty() && needed.len() <= 3, "{needed:?}");
        assert_eq!(
            required_lights(&plane, &light, utia.get(AngularMode::Nearest), 81).len(),
            1
        );
        // From below the plane nothing is needed.
        let below = [Emitter::Directional { direction: Vec3::Z }];
        assert!(
            required_lights(&plane, &below, utia.get(AngularMode::Interpolated), 81).is_empty()
        );
    }

    #[test]
    fn a_sphere_needs_many_slices_and_priorities_are_ordered() {
        let utia = utia_maps();
        let sphere: Vec<SurfaceSample> = (0..400)
            .map(|i| {
                let (t, p) = (
                    (i / 20) as f32 / 20.0 * 3.1,
                    (i % 20) as f32 / 20.0 * std::f32::consts::TAU,
                );
                let n = Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos());
                SurfaceSample {
                    position: n,
                    frame: TangentFrame::from_normal(n),
                }
            })
            .collect();
        let light = [Emitter::Point {
            position: Vec3::new(0.0, 0.0, 5.0),
        }];
        let needed = required_lights(&sphere, &light, utia.get(AngularMode::Interpolated), 81);
        assert!(needed.len() > 20, "{}", needed.len());
        assert!(needed.windows(2).all(|w| w[0].1 >= w[1].1));
    }

    #[test]
    fn shares_meet_needs_first_and_never_pass_the_budget() {
        let c = |need, most| Claim { need, most };
        // Everything fits: each keeps every slice.
        assert_eq!(share_budget(100, &[c(10, 30), c(20, 40)]), vec![30, 40]);
        // One claim: as before the budget was shared, min(budget, most).
        assert_eq!(share_budget(25, &[c(10, 30)]), vec![25]);
        // Needs fit, the rest goes towards the caches in equal parts.
        assert_eq!(share_budget(60, &[c(10, 100), c(20, 100)]), vec![25, 35]);
        // Needs do not fit: the small one gets all it needs, the others split the rest.
        assert_eq!(
            share_budget(50, &[c(5, 50), c(40, 50), c(40, 50)]),
            vec![5, 22, 23]
        );
        for budget in [0u64, 1, 7, 64, 1000] {
            let claims = [c(3, 9), c(0, 0), c(50, 60), c(7, 7)];
            let shares = share_budget(budget, &claims);
            assert!(shares.iter().sum::<u64>() <= budget, "{budget}: {shares:?}");
            for (s, claim) in shares.iter().zip(&claims) {
                assert!(*s <= claim.most.max(claim.need));
            }
        }
    }
}
