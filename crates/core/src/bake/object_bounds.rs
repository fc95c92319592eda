//! Where the toggleable objects can be: one padded axis-aligned box per object, so a shadow
//! ray that meets none of them needs no walk of the toggleable BVH (issue 13: each shadow ray
//! walked two BVHs).
//!
//! The test only ever says "cannot meet" when exact arithmetic agrees: each box is its
//! object's triangles' bounds grown by a pad far above float error (`PAD_OF_EXTENT` of the
//! object's diagonal plus `PAD_OF_MAGNITUDE` of its coordinates, against ~10⁻⁷ rounding), the
//! region a batch of segments lies in grows it by `PAD_OF_MAGNITUDE` of the region's own
//! coordinates (a far origin rounds more), the t interval is widened by the same room (the
//! triangle test's t = n·(v₀ − o)/(n·d) loses precision at grazing angles, its barycentrics do
//! not), and a ray with a direction component too small to divide by is always "may meet". A
//! hit the BVH walk finds lies on a triangle inside its box at t ∈ [t_min, t_max], so where the
//! test says no, the walk finds nothing: skipping it changes no result.

use glam::Vec3A;
use obvhs::ray::Ray;

/// Pad of an object's box, as a share of its diagonal.
const PAD_OF_EXTENT: f32 = 1e-3;
/// Pad of an object's box, as a share of its largest coordinate's magnitude (a flat object
/// far from the origin still gets a pad many ulps wide).
pub(crate) const PAD_OF_MAGNITUDE: f32 = 1e-4;
/// A ray tests at most this many boxes itself; with more near it, the BVH walk (eight boxes
/// a node, in SIMD) sorts them out faster, so it walks.
const MOST_BOXES_PER_RAY: usize = 6;
/// Direction components smaller than this are not divided by (the ray is "may meet").
const SMALLEST_COMPONENT: f32 = 1e-20;

/// An axis-aligned box; empty (min > max) until a point is added.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    /// The smallest corner (+∞ on every axis while empty).
    pub min: Vec3A,
    /// The largest corner (−∞ on every axis while empty).
    pub max: Vec3A,
}

impl Default for Bounds {
    fn default() -> Self {
        Bounds::EMPTY
    }
}

impl Bounds {
    /// The box that holds no point (min +∞, max −∞): adding a point makes it that point.
    pub const EMPTY: Bounds = Bounds {
        min: Vec3A::splat(f32::INFINITY),
        max: Vec3A::splat(f32::NEG_INFINITY),
    };

    pub(crate) fn add(&mut self, point: Vec3A) {
        self.min = self.min.min(point);
        self.max = self.max.max(point);
    }

    /// The segment of `ray` from t_min to t_max: both ends. The segment lies in their box.
    pub fn add_segment(&mut self, ray: &Ray) {
        self.add(ray.origin + ray.direction * ray.tmin);
        self.add(ray.origin + ray.direction * ray.tmax);
    }

    /// Whether the box holds no point (min > max on some axis).
    pub fn is_empty(&self) -> bool {
        self.min.cmpgt(self.max).any()
    }

    /// Whether the two boxes share a point (touching counts).
    pub fn overlaps(&self, other: &Bounds) -> bool {
        self.min.cmple(other.max).all() && other.min.cmple(self.max).all()
    }

    /// The largest coordinate's magnitude.
    pub(crate) fn magnitude(&self) -> f32 {
        self.min.abs().max(self.max.abs()).max_element()
    }

    /// Grown by `pad` on every side.
    pub(crate) fn padded(&self, pad: f32) -> Bounds {
        Bounds {
            min: self.min - Vec3A::splat(pad),
            max: self.max + Vec3A::splat(pad),
        }
    }
}

/// A box an object lies in, padded, and the pad (which also widens the ray's t interval).
#[derive(Clone, Copy, Debug)]
struct ObjectBox {
    object: u32,
    bounds: Bounds,
    pad: f32,
}

/// Every toggleable object's padded box.
#[derive(Clone, Debug, Default)]
pub struct ObjectBounds {
    boxes: Vec<ObjectBox>,
}

/// A ray's reciprocal direction, or None where a component is too small to divide by.
fn reciprocal(direction: Vec3A) -> Option<Vec3A> {
    if direction.abs().min_element() < SMALLEST_COMPONENT || !direction.is_finite() {
        return None;
    }
    Some(direction.recip())
}

impl ObjectBounds {
    /// From (object, triangle) pairs: each object's box holds all of its triangles.
    pub fn new(triangles: impl IntoIterator<Item = (u32, [Vec3A; 3])>) -> ObjectBounds {
        let mut raw: Vec<(u32, Bounds)> = Vec::new();
        for (object, positions) in triangles {
            let index = match raw.iter().position(|(o, _)| *o == object) {
                Some(index) => index,
                None => {
                    raw.push((object, Bounds::EMPTY));
                    raw.len() - 1
                }
            };
            for p in positions {
                raw[index].1.add(p);
            }
        }
        let boxes = raw
            .into_iter()
            .filter(|(_, b)| !b.is_empty())
            .map(|(object, bounds)| {
                let extent = (bounds.max - bounds.min).length();
                let pad = PAD_OF_EXTENT * extent + PAD_OF_MAGNITUDE * bounds.magnitude();
                ObjectBox {
                    object,
                    bounds: bounds.padded(pad),
                    pad,
                }
            })
            .collect();
        ObjectBounds { boxes }
    }

    /// How many objects have a box (those with at least one triangle).
    pub fn len(&self) -> usize {
        self.boxes.len()
    }

    /// Whether no object has a box: then no segment can meet one.
    pub fn is_empty(&self) -> bool {
        self.boxes.is_empty()
    }

    /// The boxes that overlap `region` (the only ones a segment inside it can meet), grown by
    /// the region's rounding room, ready for `NearBoxes::segment_may_meet`.
    pub fn near(&self, region: &Bounds, near: &mut NearBoxes) {
        near.boxes.clear();
        if region.is_empty() {
            return;
        }
        // s = `PAD_OF_MAGNITUDE` of the region's largest coordinate: at least that of either
        // end of any segment in it (a far origin rounds more).
        let grow = PAD_OF_MAGNITUDE * region.magnitude();
        let region = region.padded(grow);
        near.boxes.extend(
            self.boxes
                .iter()
                .filter(|b| b.bounds.overlaps(&region))
                .map(|b| b.grown(grow)),
        );
    }

    /// Whether the segment of `ray` can meet any object's box: each box grown by the
    /// segment's own rounding room, as `near` grows them for a region.
    pub fn segment_may_meet_any(&self, ray: &Ray) -> bool {
        segment_may_meet(ray, self.boxes.len(), || {
            let mut region = Bounds::EMPTY;
            region.add_segment(ray);
            let grow = PAD_OF_MAGNITUDE * region.magnitude();
            self.boxes.iter().map(move |b| b.grown(grow))
        })
    }
}

impl ObjectBox {
    /// The box grown by a region's rounding room `grow`.
    fn grown(&self, grow: f32) -> GrownBox {
        GrownBox {
            object: self.object,
            bounds: self.bounds.padded(grow),
            room: self.pad + grow,
        }
    }
}

/// Whether the segment of `ray` can meet one of `count` boxes (made by `boxes` only when they
/// must be tested): none can meet no box; more than `MOST_BOXES_PER_RAY`, or a direction too
/// small to invert, answer "may" without a test (the BVH walk is then cheaper, or needed).
fn segment_may_meet<I: Iterator<Item = GrownBox>>(
    ray: &Ray,
    count: usize,
    boxes: impl FnOnce() -> I,
) -> bool {
    if count == 0 {
        return false;
    }
    if count > MOST_BOXES_PER_RAY {
        return true;
    }
    let Some(inverse) = reciprocal(ray.direction) else {
        return true;
    };
    let per_length = ray.direction.length_recip();
    boxes().any(|b| slab_test(ray, inverse, per_length, &b))
}

/// An object's box grown by a region's rounding room s, and the room in space, pad + s, that
/// also widens a ray's t interval.
#[derive(Clone, Copy, Debug)]
struct GrownBox {
    object: u32,
    bounds: Bounds,
    room: f32,
}

/// The boxes near one region (`ObjectBounds::near`): what its segments test.
#[derive(Clone, Debug, Default)]
pub struct NearBoxes {
    boxes: Vec<GrownBox>,
}

impl NearBoxes {
    /// Whether no box is near the region: its segments then meet no toggleable object.
    pub fn is_empty(&self) -> bool {
        self.boxes.is_empty()
    }

    /// The objects whose boxes these are, in order.
    pub fn objects(&self) -> impl Iterator<Item = u32> + '_ {
        self.boxes.iter().map(|b| b.object)
    }

    /// Whether the segment of `ray`, which lies in the region these boxes were picked for,
    /// can meet any of them.
    pub fn segment_may_meet(&self, ray: &Ray) -> bool {
        segment_may_meet(ray, self.boxes.len(), || self.boxes.iter().copied())
    }
}

/// Slab test (Kay–Kajiya): on each axis the ray o + t·d is inside the box for
/// t ∈ [(min − o)/d, (max − o)/d] (swapped where d < 0); it meets the box where the three
/// intervals and [t_min − r, t_max + r] overlap, r = room/|d|.
fn slab_test(ray: &Ray, inverse: Vec3A, per_length: f32, grown: &GrownBox) -> bool {
    let to_min = (grown.bounds.min - ray.origin) * inverse;
    let to_max = (grown.bounds.max - ray.origin) * inverse;
    let room = grown.room * per_length;
    let near = to_min.min(to_max).max_element().max(ray.tmin - room);
    let far = to_min.max(to_max).min_element().min(ray.tmax + room);
    near <= far
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    fn unit_cube_at(offset: Vec3) -> Vec<[Vec3; 3]> {
        vec![
            [offset, offset + Vec3::X, offset + Vec3::Y],
            [offset + Vec3::ONE, offset + Vec3::X, offset + Vec3::Z],
        ]
    }

    fn bounds_of(objects: &[(u32, Vec<[Vec3; 3]>)]) -> ObjectBounds {
        ObjectBounds::new(
            objects
                .iter()
                .flat_map(|(o, tris)| tris.iter().map(move |t| (*o, t.map(Vec3A::from)))),
        )
    }

    fn segment(from: Vec3, to: Vec3) -> Ray {
        let span = Vec3A::from(to - from);
        let length = span.length();
        Ray::new(Vec3A::from(from), span / length, 0.0, length)
    }

    #[test]
    fn segments_that_pass_a_box_may_meet_it_and_those_that_stop_short_do_not() {
        let bounds = bounds_of(&[(3, unit_cube_at(Vec3::ZERO))]);
        let may_meet = |ray: &Ray| {
            let mut region = Bounds::EMPTY;
            region.add_segment(ray);
            let mut near = NearBoxes::default();
            bounds.near(&region, &mut near);
            let picked = near.segment_may_meet(ray);
            // Without the region's pick, a ray tests every box itself: never a skip the
            // pick would not make (axis-parallel rays fall back to "may meet" there).
            assert!(bounds.segment_may_meet_any(ray) || !picked);
            picked
        };
        // Straight through, and diagonally through a corner region.
        assert!(may_meet(&segment(
            Vec3::new(-1.0, 0.5, 0.5),
            Vec3::new(2.0, 0.5, 0.5)
        )));
        assert!(may_meet(&segment(
            Vec3::new(-1.0, -1.0, -1.0),
            Vec3::new(2.0, 2.0, 2.0)
        )));
        // Stops 0.5 short of the box; passes beside it; points away from it.
        assert!(!may_meet(&segment(
            Vec3::new(-1.5, 0.5, 0.5),
            Vec3::new(-0.5, 0.5, 0.5)
        )));
        assert!(!may_meet(&segment(
            Vec3::new(-1.0, 1.5, 0.5),
            Vec3::new(2.0, 1.5, 0.5)
        )));
        assert!(!may_meet(&segment(
            Vec3::new(-1.0, 0.5, 0.5),
            Vec3::new(-3.0, 0.5, 0.5)
        )));
        // A ray with zero direction components is "may meet" wherever its region is near the
        // box: it is never wrongly skipped, though this one passes beside it.
        let parallel = Ray::new(Vec3A::new(-1.0, 1.001, 0.5), Vec3A::X, 0.0, 3.0);
        assert!(may_meet(&parallel));
        assert!(!NearBoxes::default().segment_may_meet(&parallel));
    }

    #[test]
    fn a_segment_ending_exactly_on_a_face_may_meet_it() {
        // The pad keeps rounding at the box's own faces from skipping a real hit.
        let bounds = bounds_of(&[(0, unit_cube_at(Vec3::splat(1000.0)))]);
        let face = Vec3::new(1000.0, 1000.5, 1000.5);
        let ray = segment(Vec3::new(990.0, 1000.3, 1000.7), face);
        assert!(bounds.segment_may_meet_any(&ray));
    }

    #[test]
    fn near_keeps_only_boxes_overlapping_the_region() {
        let bounds = bounds_of(&[
            (0, unit_cube_at(Vec3::ZERO)),
            (1, unit_cube_at(Vec3::new(10.0, 0.0, 0.0))),
        ]);
        let mut region = Bounds::EMPTY;
        region.add_segment(&segment(
            Vec3::new(9.0, 0.5, 0.5),
            Vec3::new(12.0, 0.5, 0.5),
        ));
        let mut near = NearBoxes::default();
        bounds.near(&region, &mut near);
        assert_eq!(near.objects().collect::<Vec<_>>(), vec![1]);
        bounds.near(&Bounds::EMPTY, &mut near);
        assert!(near.is_empty());
        assert_eq!(bounds.len(), 2);
    }
}
