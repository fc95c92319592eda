//! A light prepared for sampling (pbrt's `Light::SampleLi`): the irradiance it sends to a
//! surface point, before any visibility test.
//!
//! One interface for every kind: `SampledLight::prepare(point)` readies a light for one point
//! (an emitter of a few triangles weighs them by the solid angle they subtend there), then
//! `sample_li(prepared, u, …)` turns a point in [0,1)² into a direction, where a shadow ray
//! must stop, and the unoccluded irradiance E (lux, RGB) of that sample; the caller averages
//! `samples_per_point()` of them. The bake and the reference rebake call the same samplers with
//! the same `u`, so they see the same samples.
//!
//! Area lights are sampled by solid angle (`spherical_triangle`): pdf 1/Ω, E = L · cos θ · Ω,
//! bounded however close the emitter is. A triangle that subtends less than
//! `MIN_SOLID_ANGLE` is small and far, and is sampled by area (pdf d² / (A cos θₑ)). Which
//! triangle: with probability ∝ its solid angle from the point (≤ 64 triangles), ∝ a cheap
//! stand-in for it (≤ 4096), or ∝ area (more); the estimate divides by that probability, so
//! each choice is unbiased and only the noise differs.
//!
//! An emissive texture scales the luminance point by point: L(x) = L · texture(uv(x)); each
//! triangle's choice weight is multiplied by its `power` (the texture's mean over it), so a
//! black triangle is never chosen and a dim one seldom, and within a textured triangle a
//! piece of about one texture texel is picked by its power before it is sampled
//! (`emitter`), so emission is sampled texel by texel.

use glam::{DVec2, Vec2, Vec3};

use super::bilinear::sample_bilinear;
use super::discrete_distribution::pick;
use super::emitter;
pub use super::emitter::EmitterTriangle;
use super::ray_spawn::offset_at_magnitude;
pub use super::shading_point::ShadingPoint;
use super::spherical_triangle::{SphericalTriangle, MIN_SOLID_ANGLE};
use crate::scene::{Light, LightKind, Scene};

/// One sample of a light at a point (`SampledLight::sample_li`): where it comes from, where
/// its shadow ray stops, and the irradiance it brings if nothing blocks it.
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    /// Unit vector from the point towards the light.
    pub direction: Vec3,
    /// Distance to the light sample; `f32::INFINITY` for directional lights.
    pub distance: f32,
    /// Where a shadow ray towards the sample must stop: the sampled point itself, or on an
    /// emitter, that point lifted off the emitter towards the lit point by its float error
    /// (so the emitter cannot shadow itself). None for a light at infinity.
    pub end: Option<Vec3>,
    /// Unoccluded irradiance of this one sample, lux per channel.
    pub irradiance: Vec3,
}

/// One light of the scene readied for sampling: `prepare` it for a point, then draw
/// `samples_per_point` samples of it with `sample_li`.
pub enum SampledLight {
    /// A point light: E = I · cos θ / d² · window(d), one sample per point.
    Point {
        /// Its world-space position.
        position: Vec3,
        /// Intensity I, colour × intensity in cd per channel.
        emission: Vec3,
        /// glTF's range: the light fades by clamp(1 − (d/range)⁴, 0, 1) (None: no fade).
        range: Option<f32>,
    },
    /// A spot light: a point light times the cone's falloff clamp(cos θ_s · s + o, 0, 1)²,
    /// θ_s the angle off its axis, o = −cos θ_o · s.
    Spot {
        /// Its world-space position.
        position: Vec3,
        /// Unit vector along its axis, the way it points.
        direction: Vec3,
        /// Intensity I on its axis, colour × intensity in cd per channel.
        emission: Vec3,
        /// glTF's range: the light fades by clamp(1 − (d/range)⁴, 0, 1) (None: no fade).
        range: Option<f32>,
        /// cos θ_o, θ_o the outer cone angle: no light beyond it.
        cos_outer: f32,
        /// s = 1 / max(0.001, cos θ_i − cos θ_o), θ_i the inner cone angle.
        angle_scale: f32,
    },
    /// A directional light (a sun): E = E⊥ · cos θ, sampled over its disc when it has one.
    Directional {
        /// Unit vector the light travels along.
        direction: Vec3,
        /// E⊥, the illuminance at normal incidence: colour × intensity in lux per channel.
        illuminance: Vec3,
        /// Cosine of the disc's angular radius (1 for a sharp sun).
        cos_radius: f32,
        /// Samples per point: `BakeOptions::directional_samples` for a disc, 1 for a sharp
        /// sun.
        samples: u32,
    },
    /// An emissive mesh: per sample one triangle is chosen (∝ its solid angle, a stand-in for
    /// it, or its area, each × its power), then sampled by solid angle, or by area when it is
    /// small and far.
    Area {
        /// Its emitting triangles, prepared for sampling.
        triangles: Vec<EmitterTriangle>,
        /// Running sums of area × power (`EmitterTriangle::power`), and their total.
        cumulative_area: Vec<f32>,
        /// Σ area × power over its triangles (the last running sum).
        total_area: f32,
        /// Samples per point (`BakeOptions::area_samples`, at least 1).
        samples: u32,
    },
}

/// Emitters of at most this many triangles choose a triangle by the solid angle it subtends
/// from the point (all of them are measured once per point, ≈ 0.1 µs each).
pub const SOLID_ANGLE_CHOICE_TRIANGLES: usize = 64;
/// Emitters of up to this many choose by a cheap stand-in for it (`solid_angle_proxy`);
/// larger ones by area. Either way the chosen triangle is then sampled by solid angle.
pub const PROXY_CHOICE_TRIANGLES: usize = 4096;

/// How one emitting triangle is sampled from one point.
#[derive(Clone, Copy, Debug)]
enum TriangleView {
    /// Uniformly in the solid angle it subtends, warped by the bilinear corner weights
    /// (`SphericalTriangle::corner_weights`) of the point's normal; None where they are
    /// so even (`WARP_MIN_SPREAD`) that the warp would change nothing worth its cost.
    Spherical(SphericalTriangle, Option<[f64; 4]>),
    /// Uniformly by area: it is small and far (Ω < `MIN_SOLID_ANGLE`).
    ByArea,
}

/// A triangle as seen from a point: how to sample it and its solid angle (approximate when it
/// is sampled by area). None where it sends the point nothing: the point behind a one-sided
/// emitter, in the emitter's plane, or with the whole triangle below its horizon.
fn view_triangle(emitter: &EmitterTriangle, point: &ShadingPoint) -> Option<(TriangleView, f64)> {
    let p = point.position.as_dvec3();
    let [v0, v1, v2] = emitter.vertices;
    // Signed height of the point over the emitter's plane (+: its front).
    let height = (p - v0).dot(emitter.normal64);
    if height == 0.0 || (!emitter.double_sided && height < 0.0) {
        return None;
    }
    let n = point.normal.as_dvec3();
    if emitter.vertices.iter().all(|&v| n.dot(v - p) <= 0.0) {
        return None;
    }
    match SphericalTriangle::new(p, [v0, v1, v2]) {
        Some(s) if s.solid_angle() >= MIN_SOLID_ANGLE => Some((
            TriangleView::Spherical(s, warp_weights(s.corner_weights(n))),
            s.solid_angle(),
        )),
        Some(s) => Some((TriangleView::ByArea, s.solid_angle())),
        None => {
            // Too far or too thin for its triple product: Ω ≈ A · cos θₑ / d² at the centroid.
            let centroid = (v0 + v1 + v2) / 3.0;
            let d2 = (centroid - p).length_squared();
            let omega = emitter.area as f64 * height.abs() / (d2 * d2.sqrt());
            (omega > 0.0 && omega.is_finite()).then_some((TriangleView::ByArea, omega))
        }
    }
}

/// Corner weights whose largest is within this factor of their smallest warp nothing worth
/// the warp's two square roots and divisions per sample: cos θ varies by less than 2 %
/// across the triangle, and the uniform sample's estimate L · cos θ · Ω varies as little.
const WARP_MIN_SPREAD: f64 = 1.02;

/// `weights` for the bilinear warp, or None when they are even enough to sample uniformly.
fn warp_weights(weights: [f64; 4]) -> Option<[f64; 4]> {
    let largest = weights.iter().fold(0.0f64, |m, &w| m.max(w));
    let smallest = weights.iter().fold(f64::INFINITY, |m, &w| m.min(w));
    (largest > smallest * WARP_MIN_SPREAD).then_some(weights)
}

/// A stand-in for the solid angle of a triangle from a point, for choosing among many:
/// w = min(2π, A / d²) with d the distance to the centroid (the solid angle of a disc of area A
/// facing the point, as long as d is large). It need not be exact, only positive wherever the
/// triangle sends light (the estimate divides by the probability it gives); 0 where it cannot.
fn solid_angle_proxy(emitter: &EmitterTriangle, point: &ShadingPoint) -> f64 {
    let p = point.position.as_dvec3();
    let height = (p - emitter.vertices[0]).dot(emitter.normal64);
    let n = point.normal.as_dvec3();
    if height == 0.0
        || (!emitter.double_sided && height < 0.0)
        || emitter.vertices.iter().all(|&v| n.dot(v - p) <= 0.0)
    {
        return 0.0;
    }
    let [v0, v1, v2] = emitter.vertices;
    let d2 = ((v0 + v1 + v2) / 3.0 - p).length_squared();
    let w = (emitter.area as f64 / d2).min(std::f64::consts::TAU);
    if w.is_finite() {
        w.max(f64::MIN_POSITIVE)
    } else {
        std::f64::consts::TAU
    }
}

/// A light readied for the samples of one point; reused from point to point (`prepare`).
#[derive(Default)]
pub struct PreparedPoint {
    point: ShadingPoint,
    choice: TriangleChoice,
    /// For `BySolidAngle`: each triangle's view from the point (None: it sends nothing), and
    /// the cumulative sums of their solid angles.
    views: Vec<Option<TriangleView>>,
    cumulative: Vec<f64>,
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
enum TriangleChoice {
    /// Not an area light, or an emitter of many triangles: chosen by area, per sample.
    #[default]
    PerSample,
    /// An emitter of few triangles: chosen with probability Ωᵢ / Σ Ω.
    BySolidAngle,
    /// An emitter of many: chosen with probability wᵢ / Σ w (`solid_angle_proxy`).
    ByProxy,
    /// No part of the light reaches the point.
    Dark,
}

/// glTF's recommended range window: clamp(1 − (d/range)⁴, 0, 1).
fn range_window(distance: f32, range: Option<f32>) -> f32 {
    match range {
        Some(range) => (1.0 - (distance / range).powi(4)).clamp(0.0, 1.0),
        None => 1.0,
    }
}

impl SampledLight {
    /// `area_samples` and `directional_samples` are the per-point sample counts of area
    /// lights and of suns with a non-zero angular radius.
    pub fn new(
        light: &Light,
        scene: &Scene,
        area_samples: u32,
        directional_samples: u32,
    ) -> SampledLight {
        let emission = light.emission();
        match &light.kind {
            LightKind::Point { position, range } => SampledLight::Point {
                position: Vec3::from(*position),
                emission,
                range: *range,
            },
            LightKind::Spot {
                position,
                direction,
                inner_cone_angle,
                outer_cone_angle,
                range,
            } => {
                // glTF: attenuation = clamp(cos θ · s + o, 0, 1)², s = 1 / max(0.001, cos θ_i − cos θ_o),
                // o = −cos θ_o · s.
                let (cos_inner, cos_outer) = (inner_cone_angle.cos(), outer_cone_angle.cos());
                SampledLight::Spot {
                    position: Vec3::from(*position),
                    direction: Vec3::from(*direction).normalize(),
                    emission,
                    range: *range,
                    cos_outer,
                    angle_scale: 1.0 / (cos_inner - cos_outer).max(0.001),
                }
            }
            LightKind::Directional {
                direction,
                angular_radius,
            } => SampledLight::Directional {
                direction: Vec3::from(*direction).normalize(),
                illuminance: emission,
                cos_radius: angular_radius.cos(),
                samples: if *angular_radius > 0.0 {
                    directional_samples.max(1)
                } else {
                    1
                },
            },
            LightKind::Area { triangles, .. } => {
                let emitters = emitter::emitters(scene, triangles);
                let mut cumulative_area = Vec::with_capacity(emitters.len());
                let mut total_area = 0.0f32;
                for emitter in &emitters {
                    total_area += (emitter.area as f64 * emitter.power) as f32;
                    cumulative_area.push(total_area);
                }
                SampledLight::Area {
                    triangles: emitters,
                    cumulative_area,
                    total_area,
                    samples: area_samples.max(1),
                }
            }
        }
    }

    /// How many samples a point takes of this light (their mean is the estimate).
    pub fn samples_per_point(&self) -> u32 {
        match self {
            SampledLight::Point { .. } | SampledLight::Spot { .. } => 1,
            SampledLight::Directional { samples, .. } | SampledLight::Area { samples, .. } => {
                *samples
            }
        }
    }

    /// Readies the light for the samples of one point, in `prepared` (whose buffers are
    /// reused): for an emitter of at most `SOLID_ANGLE_CHOICE_TRIANGLES` triangles, each
    /// triangle's view and solid angle; of at most `PROXY_CHOICE_TRIANGLES`, each one's
    /// `solid_angle_proxy`.
    pub fn prepare(&self, point: &ShadingPoint, prepared: &mut PreparedPoint) {
        prepared.point = *point;
        prepared.choice = TriangleChoice::PerSample;
        prepared.views.clear();
        prepared.cumulative.clear();
        let SampledLight::Area { triangles, .. } = self else {
            return;
        };
        if triangles.len() > PROXY_CHOICE_TRIANGLES {
            return;
        }
        let mut total = 0.0;
        if triangles.len() > SOLID_ANGLE_CHOICE_TRIANGLES {
            for emitter in triangles {
                total += solid_angle_proxy(emitter, point) * emitter.power;
                prepared.cumulative.push(total);
            }
            prepared.choice = if total > 0.0 {
                TriangleChoice::ByProxy
            } else {
                TriangleChoice::Dark
            };
            return;
        }
        for emitter in triangles {
            let view = view_triangle(emitter, point).map(|(view, omega)| {
                total += omega * emitter.power;
                view
            });
            prepared.views.push(view);
            prepared.cumulative.push(total);
        }
        prepared.choice = if total > 0.0 {
            TriangleChoice::BySolidAngle
        } else {
            TriangleChoice::Dark
        };
    }

    /// One sample at a prepared point. `min_distance` bounds the 1/d² singularity of point
    /// and spot lights and of area samples taken by area: distances below it count as it.
    pub fn sample_li(
        &self,
        prepared: &PreparedPoint,
        u: Vec2,
        min_distance: f32,
    ) -> Option<LightSample> {
        let point = &prepared.point;
        match self {
            SampledLight::Point {
                position,
                emission,
                range,
            } => {
                let (direction, distance, cos_theta) = towards(point, *position)?;
                // E = I · cos θ / d² · window(d)
                let d = distance.max(min_distance);
                let irradiance = *emission * (cos_theta / (d * d) * range_window(distance, *range));
                Some(LightSample {
                    direction,
                    distance,
                    end: Some(*position),
                    irradiance,
                })
            }
            SampledLight::Spot {
                position,
                direction: axis,
                emission,
                range,
                cos_outer,
                angle_scale,
            } => {
                let (direction, distance, cos_theta) = towards(point, *position)?;
                let cone = ((axis.dot(-direction) - cos_outer) * angle_scale).clamp(0.0, 1.0);
                let d = distance.max(min_distance);
                let irradiance = *emission
                    * (cos_theta * cone * cone / (d * d) * range_window(distance, *range));
                Some(LightSample {
                    direction,
                    distance,
                    end: Some(*position),
                    irradiance,
                })
            }
            SampledLight::Directional {
                direction,
                illuminance,
                cos_radius,
                samples,
            } => {
                let to_light = if *samples > 1 {
                    sample_cone(-*direction, *cos_radius, u)
                } else {
                    -*direction
                };
                let cos_theta = point.normal.dot(to_light);
                if cos_theta <= 0.0 {
                    return None;
                }
                // E = E⊥ · cos θ: the sun's illuminance at normal incidence, projected.
                Some(LightSample {
                    direction: to_light,
                    distance: f32::INFINITY,
                    end: None,
                    irradiance: *illuminance * cos_theta,
                })
            }
            SampledLight::Area {
                triangles,
                cumulative_area,
                ..
            } => sample_emitter(triangles, cumulative_area, prepared, u, min_distance),
        }
    }
}

/// One sample of an emitter at a prepared point: a triangle picked (probability `chosen`,
/// u.x reused within its slice), a piece of it if it is cut, then a direction in it by solid
/// angle or a point on it by area.
fn sample_emitter(
    triangles: &[EmitterTriangle],
    cumulative_area: &[f32],
    prepared: &PreparedPoint,
    u: Vec2,
    min_distance: f32,
) -> Option<LightSample> {
    let point = &prepared.point;
    let u = u.as_dvec2();
    // Pick a triangle (probability `chosen`), reusing u.x within its slice. The
    // view is borrowed where `prepare` made it (no copy per sample).
    let computed_view;
    let (index, ux, chosen, view) = match prepared.choice {
        TriangleChoice::Dark => return None,
        TriangleChoice::BySolidAngle => {
            let (index, ux, chosen) = pick(&prepared.cumulative, u.x)?;
            (index, ux, chosen, prepared.views[index].as_ref()?)
        }
        TriangleChoice::ByProxy => {
            let (index, ux, chosen) = pick(&prepared.cumulative, u.x)?;
            computed_view = view_triangle(&triangles[index], point)?.0;
            (index, ux, chosen, &computed_view)
        }
        TriangleChoice::PerSample => {
            // Probability: the triangle's slice of area × power.
            let (index, ux, chosen) = pick_by_area(cumulative_area, u.x)?;
            computed_view = view_triangle(&triangles[index], point)?.0;
            (index, ux, chosen, &computed_view)
        }
    };
    // A textured triangle cut into pieces: one picked by its power, then sampled.
    let whole = &triangles[index];
    let piece_view;
    let (emitter, ux, chosen, view) = if whole.is_cut() {
        let (piece, ux, probability) = whole.pick_piece(ux)?;
        piece_view = view_triangle(piece, point)?.0;
        (piece, ux, chosen * probability, &piece_view)
    } else {
        (whole, ux, chosen, view)
    };
    let u = DVec2::new(ux, u.y);
    match view {
        TriangleView::Spherical(spherical, weights) => {
            sample_solid_angle(emitter, point, spherical, *weights, u, chosen)
        }
        TriangleView::ByArea => sample_area(emitter, point, u, chosen, min_distance),
    }
}

/// `pick` over f32 cumulative areas.
fn pick_by_area(cumulative_area: &[f32], x: f64) -> Option<(usize, f64, f64)> {
    let total = *cumulative_area.last()? as f64;
    let target = x * total;
    let index = cumulative_area
        .partition_point(|&c| (c as f64) <= target)
        .min(cumulative_area.len() - 1);
    let start = if index == 0 {
        0.0
    } else {
        cumulative_area[index - 1] as f64
    };
    let slice = (cumulative_area[index] as f64 - start).max(f64::MIN_POSITIVE);
    let rescaled = ((target - start) / slice).clamp(0.0, 1.0 - f64::EPSILON);
    Some((index, rescaled, slice / total))
}

/// A direction in the triangle's solid angle, uniform but for a bilinear warp of u towards
/// the vertices of large cos θ (`bilinear`, weights `corner_weights`, density p_w): pdf
/// p = chosen · p_w / Ω, so E = L · cos θ / p = L · cos θ · Ω / (chosen · p_w) (the emitted
/// radiance is L towards every point in front of it, and the view already excluded the back
/// of a one-sided emitter).
fn sample_solid_angle(
    emitter: &EmitterTriangle,
    point: &ShadingPoint,
    spherical: &SphericalTriangle,
    weights: Option<[f64; 4]>,
    u: DVec2,
    chosen: f64,
) -> Option<LightSample> {
    let (warped, warp_pdf) = match weights {
        Some(weights) => sample_bilinear(u, weights),
        None => (u, 1.0),
    };
    let direction = spherical.sample(warped)?;
    let cos_theta = point.normal.as_dvec3().dot(direction);
    if cos_theta <= 0.0 {
        return None;
    }
    // Where the direction meets the emitter's plane: t = (v₀ − p)·n / (d·n).
    let p = point.position.as_dvec3();
    let along = direction.dot(emitter.normal64);
    let distance = (emitter.vertices[0] - p).dot(emitter.normal64) / along;
    if !(distance > 0.0 && distance.is_finite()) {
        return None;
    }
    let target = (p + direction * distance).as_vec3();
    let irradiance = emitter.luminance_at(target)
        * (cos_theta * spherical.solid_angle() / (chosen * warp_pdf)) as f32;
    Some(LightSample {
        direction: direction.as_vec3(),
        distance: distance as f32,
        end: Some(lift_off_emitter(emitter, target, point.position)),
        irradiance,
    })
}

/// A point uniform on the triangle's area: pdf p = chosen / A per unit area, so
/// E = L · cos θ · cos θₑ / d² / p.
fn sample_area(
    emitter: &EmitterTriangle,
    point: &ShadingPoint,
    u: DVec2,
    chosen: f64,
    min_distance: f32,
) -> Option<LightSample> {
    // Uniform point on the triangle: b1 = 1 − √u.x, b2 = u.y·√u.x.
    let root = (u.x as f32).sqrt();
    let q = emitter.p0 + emitter.edge1 * (1.0 - root) + emitter.edge2 * (u.y as f32 * root);
    let (direction, distance, cos_theta) = towards(point, q)?;
    let facing = -emitter.normal.dot(direction);
    let cos_emitter = if emitter.double_sided {
        facing.abs()
    } else {
        facing
    };
    if cos_emitter <= 0.0 {
        return None;
    }
    let d = distance.max(min_distance);
    let irradiance = emitter.luminance_at(q)
        * (cos_theta * cos_emitter / (d * d) * (emitter.area as f64 / chosen) as f32);
    Some(LightSample {
        direction,
        distance,
        end: Some(lift_off_emitter(emitter, q, point.position)),
        irradiance,
    })
}

/// `target`, a point of the emitter, moved off its plane towards `from`'s side by the float
/// error of its coordinates (`ray_spawn`), so a segment ending there cannot reach the emitter.
fn lift_off_emitter(emitter: &EmitterTriangle, target: Vec3, from: Vec3) -> Vec3 {
    // surface_offset(target, corners), the corners' magnitude made once per emitter.
    let offset = offset_at_magnitude(target.abs().max_element().max(emitter.corner_magnitude));
    let side = if emitter.normal.dot(from - target) < 0.0 {
        -emitter.normal
    } else {
        emitter.normal
    };
    target + side * offset
}

/// Direction and distance from the point to `target`, and cos θ at the point; None if the
/// target is behind the surface or on it.
fn towards(point: &ShadingPoint, target: Vec3) -> Option<(Vec3, f32, f32)> {
    let offset = target - point.position;
    let distance = offset.length();
    if distance <= 0.0 || !distance.is_finite() {
        return None;
    }
    let direction = offset / distance;
    let cos_theta = point.normal.dot(direction);
    (cos_theta > 0.0).then_some((direction, distance, cos_theta))
}

/// Uniform direction in the cone of half-angle acos(cos_max) around `axis`.
fn sample_cone(axis: Vec3, cos_max: f32, u: Vec2) -> Vec3 {
    let cos_theta = 1.0 - u.x * (1.0 - cos_max);
    let sin_theta = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
    let phi = std::f32::consts::TAU * u.y;
    let (tangent, bitangent) = axis.any_orthonormal_pair();
    (tangent * (sin_theta * phi.cos()) + bitangent * (sin_theta * phi.sin()) + axis * cos_theta)
        .normalize()
}
