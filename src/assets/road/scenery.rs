//! Rows of trackside scenery along a road (`road.scenery`): each row walks the centre line
//! and puts an item every `every` metres, `offset` out from the road's outer edge, on the
//! ground there (down the embankment of a raised road). An item that would stand on another
//! stretch of road (the far leg of a hairpin, a crossing) or by a bridge is left out. The
//! scatter, a tree's turn and its size come from a hash of the row and the item's number, so
//! every machine lays out the same scenery. A row of rails or tyre stacks also gives the boxes
//! cars hit, merged along each side of the road (`sim::scenery::barriers_along`), as high as
//! the road beside them demands.
//! May import: glam, sim::{scenery, validate}, assets::road (its heading helper), assets::road::{centre, mesh, spec}.

use glam::Vec3;

use super::centre::{self, Sample, STEP};
use super::mesh::{Layout, EMBANKMENT_SLOPE};
use super::spec::SceneryRow;
use super::yaw_deg;
use crate::sim::scenery::{barriers_along, Barrier, SceneryItem, SceneryKind, MAX_SCENERY};
use crate::sim::validate::SpecError;

/// How far from another stretch's outer edge an item must stand (m), at most: a crown's or a
/// board's overhang. A row nearer its own edge than twice this keeps half its offset clear.
const CLEAR_OF_ROAD: f32 = 2.0;
/// Height above or below another stretch within which an item counts as standing on it (m):
/// under a bridge a tree would grow through the deck.
const CLEAR_HEIGHT: f32 = 10.0;
/// Most places the rows of one road may try: each is checked against every sample of the road
/// (at most 2,500), so this bounds a track's load time however its rows are spaced, even where
/// most places fall on another stretch and are left out.
pub const MAX_PLACES: usize = 4 * MAX_SCENERY;

/// A number in 0..1 from a row, an item and a salt: splitmix64's finaliser, exact on every
/// machine (integer arithmetic and a conversion of 24 bits).
fn unit(row: usize, item: u32, salt: u64) -> f32 {
    let mut z = ((row as u64) << 40 ^ u64::from(item) << 8 ^ salt).wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 40) as f32 / (1u64 << 24) as f32
}

/// Every row's items, in row order, and the barriers of its solid ones (merged along each
/// side), or the first row that makes too many.
pub fn lay_out(layout: &Layout<'_>, rows: &[SceneryRow]) -> Result<(Vec<SceneryItem>, Vec<Barrier>), SpecError> {
    let samples = layout.samples;
    if rows.is_empty() || samples.len() < 2 {
        return Ok((Vec::new(), Vec::new()));
    }
    let closed = layout.road.closed;
    let curvature = centre::smoothed_curvature(samples, closed, 3);
    let outer: Vec<(f32, f32)> = (0..samples.len())
        .map(|k| (layout.outer(k, true), layout.outer(k, false)))
        .collect();
    let length = centre::length(samples, closed);
    let mut items = Vec::new();
    let mut places = 0usize;
    let mut barriers = Vec::new();
    for (r, row) in rows.iter().enumerate() {
        // This row's solid items so far on each side (left, right), with the road's height.
        let mut sides: [Vec<(SceneryItem, f32)>; 2] = [Vec::new(), Vec::new()];
        let margin = CLEAR_OF_ROAD.min(row.offset * 0.5);
        let mut k = 0usize;
        let mut n = 0u32;
        let mut s = 0.0f32;
        while s < length {
            // The last sample at or before s (samples are at most STEP apart).
            while k + 1 < samples.len() && samples[k + 1].s <= s {
                k += 1;
            }
            let sample = &samples[k];
            let base = sample.centre + sample.forward * (s - sample.s);
            let along = row.span.is_none_or(|span| span.contains(sample.t)) && !layout.on_bridge(k);
            for left in [true, false] {
                n += 1;
                let bend = row.outside_of_bends <= 0.0
                    || (curvature[k].abs() * row.outside_of_bends > 1.0 && (curvature[k] > 0.0) != left);
                if !row.side.covers(left) {
                    continue;
                }
                // A place left out (off the row's span, by a bridge, not on a bend's outside,
                // on another stretch) ends the side's run of solid items: no box spans it.
                let side = usize::from(!left);
                if !along || !bend {
                    barriers.extend(barriers_along(&std::mem::take(&mut sides[side])));
                    continue;
                }
                let edge = if left { outer[k].0 } else { outer[k].1 };
                let out = row.offset + row.scatter * unit(r, n, 1);
                let top = sample.across(if left { edge } else { -edge });
                let ground = (top.y - out / EMBANKMENT_SLOPE).max(0.0);
                let sign = if left { 1.0 } else { -1.0 };
                let position = (base + sample.left * (sign * (edge + out))).with_y(ground);
                places += 1;
                if places > MAX_PLACES {
                    return Err(SpecError::new(
                        format!("scenery[{r}]"),
                        format!("the rows try more than {MAX_PLACES} places beside the road; space them wider"),
                    ));
                }
                if on_other_road(samples, &outer, position, margin) {
                    barriers.extend(barriers_along(&std::mem::take(&mut sides[side])));
                    continue;
                }
                let (yaw, scale, item_length) = match row.kind {
                    SceneryKind::Tree | SceneryKind::Pine => {
                        (360.0 * unit(r, n, 2), row.scale * (0.8 + 0.4 * unit(r, n, 3)), 4.0)
                    }
                    SceneryKind::Barrier => (yaw_deg(sample.forward), row.scale, row.every.min(50.0)),
                    SceneryKind::Banner => (yaw_deg(sample.forward), row.scale, (row.every * 0.85).clamp(0.5, 12.0)),
                    SceneryKind::Cone | SceneryKind::Tyres => (yaw_deg(sample.forward), row.scale, 4.0),
                };
                items.push(SceneryItem {
                    kind: row.kind,
                    position: position.to_array(),
                    yaw,
                    scale: scale.clamp(0.25, 4.0),
                    length: item_length,
                });
                if row.kind.solid() {
                    // Consecutive places of a side, however far apart the outside of a tight
                    // bend puts them, are one run: its boxes leave no hole between them.
                    sides[side].push((*items.last().expect("just pushed"), top.y));
                }
                if items.len() > MAX_SCENERY {
                    return Err(SpecError::new(
                        format!("scenery[{r}]"),
                        format!("the rows make more than {MAX_SCENERY} items; space them wider"),
                    ));
                }
            }
            s += row.every;
        }
        for side in &sides {
            barriers.extend(barriers_along(side));
        }
    }
    Ok((items, barriers))
}

/// Whether `p` stands within `margin` of any stretch's outer edge (its own included: a row is
/// always at least its offset out from its own edge, so only another stretch can catch it).
fn on_other_road(samples: &[Sample], outer: &[(f32, f32)], p: Vec3, margin: f32) -> bool {
    samples.iter().zip(outer).any(|(s, (left, right))| {
        let d = p - s.centre;
        let across = d.dot(s.left);
        let reach = if across >= 0.0 { *left } else { *right };
        d.dot(s.forward).abs() <= STEP && across.abs() < reach + margin && d.y.abs() <= CLEAR_HEIGHT
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::assets::road::centre::tests::square;
    use crate::assets::road::generate;
    use crate::assets::road::spec::{Side, Span};

    fn row(kind: SceneryKind, offset: f32, every: f32) -> SceneryRow {
        SceneryRow {
            kind,
            span: None,
            side: Side::Both,
            offset,
            every,
            outside_of_bends: 0.0,
            scatter: 0.0,
            scale: 1.0,
        }
    }

    fn laid_out(rows: Vec<SceneryRow>) -> Result<Vec<SceneryItem>, SpecError> {
        let mut road = square(true);
        road.scenery = rows;
        generate(&road, &|_| true).map(|(g, _)| g.scenery)
    }

    /// The least distance from `p` to the road's centre line, over the ground.
    fn from_centre(p: [f32; 3]) -> f32 {
        let road = square(true);
        let p = Vec3::from(p).with_y(0.0);
        centre::sample(&road)
            .iter()
            .map(|s| s.centre.with_y(0.0).distance(p))
            .fold(f32::INFINITY, f32::min)
    }

    #[test]
    fn a_row_stands_its_offset_out_from_the_edge_on_the_ground_every_few_metres() {
        let items = laid_out(vec![row(SceneryKind::Tree, 8.0, 10.0)]).unwrap();
        let length = centre::length(&centre::sample(&square(true)), true);
        // Both sides of a 400 m loop, one every 10 m, less the few the corners' insides drop.
        assert!(items.len() as f32 > 2.0 * length / 10.0 * 0.8, "{} items", items.len());
        let edge = 6.0 + 1.2; // half the width and the kerb band
        for item in &items {
            let d = from_centre(item.position);
            assert!(d >= edge + 8.0 - 0.5, "{item:?} is {d} m from the centre line");
            assert_eq!(item.position[1], 0.0, "{item:?} floats");
            assert!((0.8..=1.2).contains(&item.scale), "{item:?}");
        }
    }

    /// Issue 45 review: a rail far out on the outside of a bend has its places further apart
    /// than the row's spacing (they are spaced along the centre line); its run was cut at each
    /// one, leaving holes wider than a car between one-rail boxes.
    #[test]
    fn a_rail_far_out_round_a_bend_has_no_hole() {
        for side in [Side::Left, Side::Right] {
            let mut road = square(true);
            road.scenery = vec![SceneryRow {
                side,
                ..row(SceneryKind::Barrier, 40.0, 4.0)
            }];
            let (generated, _) = generate(&road, &|_| true).unwrap();
            let items = &generated.scenery;
            assert!(items.len() > 20, "{} rails", items.len());
            let widest = items
                .windows(2)
                .map(|w| Vec3::from(w[0].position).distance(Vec3::from(w[1].position)))
                .fold(0.0, f32::max);
            for w in items.windows(2) {
                let mid = (Vec3::from(w[0].position) + Vec3::from(w[1].position)) * 0.5;
                let covered = generated.barriers.iter().any(|b| {
                    let yaw = b.yaw * core::f32::consts::PI / 180.0;
                    let along = Vec3::new(libm::sinf(yaw), 0.0, libm::cosf(yaw));
                    let d = (mid - Vec3::from(b.position)).with_y(0.0);
                    d.dot(along).abs() <= b.size[2] * 0.5 && d.cross(along).y.abs() <= 0.6
                });
                assert!(
                    covered,
                    "{side:?}: no box between the rails at {mid} ({widest:.1} m apart at most)"
                );
            }
        }
    }

    #[test]
    fn nothing_stands_on_another_stretch_of_road() {
        // The loop through the square's corners is about round: from one side, the far side's
        // centre line is a diameter across. A row that far in would stand on it: left out.
        let samples = centre::sample(&square(true));
        let middle = samples.iter().map(|s| s.centre).sum::<Vec3>() / samples.len() as f32;
        let radius = samples.iter().map(|s| s.centre.distance(middle)).sum::<f32>() / samples.len() as f32;
        let across = 2.0 * radius - (6.0 + 1.2);
        let inside_far = laid_out(vec![row(SceneryKind::Cone, across, 4.0)]).unwrap();
        let near = laid_out(vec![row(SceneryKind::Cone, 20.0, 4.0)]).unwrap();
        // The outside half stays; most of the inside half goes.
        assert!(
            inside_far.len() * 4 < near.len() * 3,
            "{} vs {}",
            inside_far.len(),
            near.len()
        );
        for item in inside_far.iter().chain(&near) {
            assert!(from_centre(item.position) > 6.0 + 1.2, "{item:?} is on the road");
        }
    }

    #[test]
    fn outside_of_bends_puts_items_only_where_a_car_runs_wide() {
        let mut tyres = row(SceneryKind::Tyres, 1.0, 1.0);
        tyres.outside_of_bends = 60.0;
        let items = laid_out(vec![tyres]).unwrap();
        assert!(!items.is_empty());
        // The square's middle is (50, 50): the outside of every bend is away from it, past the
        // corners' own distance from it.
        for item in &items {
            let from_middle = Vec3::from(item.position)
                .with_y(0.0)
                .distance(Vec3::new(50.0, 0.0, 50.0));
            assert!(from_middle > 50.0, "{item:?} is on the inside");
        }
        let straights = laid_out(vec![row(SceneryKind::Tyres, 1.0, 1.0)]).unwrap();
        assert!(
            items.len() * 3 < straights.len(),
            "{} of {}",
            items.len(),
            straights.len()
        );
    }

    #[test]
    fn a_span_a_side_and_the_scatter_bound_where_items_go() {
        let mut one_side = row(SceneryKind::Pine, 5.0, 5.0);
        one_side.side = Side::Left;
        one_side.scatter = 20.0;
        one_side.span = Some(Span { from: 0.5, to: 1.5 });
        let items = laid_out(vec![one_side]).unwrap();
        assert!(!items.is_empty());
        for item in &items {
            let d = from_centre(item.position);
            assert!((5.0 + 7.2 - 0.5..=5.0 + 20.0 + 7.2 + 0.5).contains(&d), "{item:?}: {d}");
        }
        let all = laid_out(vec![row(SceneryKind::Pine, 5.0, 5.0)]).unwrap();
        assert!(items.len() * 4 < all.len());
    }

    #[test]
    fn rows_that_make_too_many_items_name_the_row() {
        let dense = || row(SceneryKind::Cone, 3.0, 0.5);
        let e = laid_out(vec![dense(), dense(), dense()]).unwrap_err();
        assert_eq!(e.field, "road.scenery[2]", "{e}");
        assert!(e.problem.contains("space them wider"), "{e}");
    }

    #[test]
    fn rows_that_try_too_many_places_are_refused_before_they_cost_a_long_load() {
        // Every place of these rows falls on the road's far side and is left out, so the item
        // cap never trips: the places tried are capped as well.
        let samples = centre::sample(&square(true));
        let middle = samples.iter().map(|s| s.centre).sum::<Vec3>() / samples.len() as f32;
        let radius = samples.iter().map(|s| s.centre.distance(middle)).sum::<f32>() / samples.len() as f32;
        let mut far = row(SceneryKind::Cone, 2.0 * radius - 7.2, 0.5);
        far.side = Side::Left;
        let e = laid_out(vec![far; 40]).unwrap_err();
        assert!(e.problem.contains("places beside the road"), "{e}");
    }

    #[test]
    fn the_same_road_lays_out_the_same_scenery() {
        let mut wood = row(SceneryKind::Tree, 10.0, 7.0);
        wood.scatter = 30.0;
        let a = laid_out(vec![wood.clone()]).unwrap();
        assert_eq!(a, laid_out(vec![wood]).unwrap());
        let turns: Vec<f32> = a.iter().map(|i| i.yaw).collect();
        assert!(turns.windows(2).any(|w| w[0] != w[1]), "every tree turned alike");
    }
}
