//! A light prepared for sampling (pbrt's `Light::SampleLi`): the irradiance it sends to a
//! surface point, before any visibility test.
//!
//! One interface for every kind: `SampledLight::sample_li(point, u)` turns a point in [0,1)² into
//! a direction, a segment length to test for shadows, and the unoccluded irradiance E (lux,
//! RGB) of that sample; the caller averages `samples_per_point()` of them. The bake and the
//! reference rebake call the same samplers with the same `u`, so they see the same samples.

use glam::{Vec2, Vec3};

use crate::scene::{AtlasSpec, Light, LightKind, Scene, SceneTriangle};

/// A point being lit: where it is, its shading normal, and the geometric normal turned to
/// the shading normal's side (shadow rays leave along it).
#[derive(Clone, Copy, Debug)]
pub struct ShadingPoint {
    pub position: Vec3,
    pub normal: Vec3,
    pub offset_normal: Vec3,
}

impl ShadingPoint {
    /// The point of `triangle` at barycentric weights (w0, w1, w2): position, the
    /// interpolated shading normal (the geometric one where it vanishes), and the geometric
    /// normal turned to the shading normal's side. None where the position is not finite.
    pub fn on_triangle(triangle: &SceneTriangle, weights: Vec3) -> Option<ShadingPoint> {
        let [w0, w1, w2] = weights.to_array();
        let t = triangle;
        let position = t.positions[0] * w0 + t.positions[1] * w1 + t.positions[2] * w2;
        let geometric = t.cross().normalize_or_zero();
        let normal =
            (t.normals[0] * w0 + t.normals[1] * w1 + t.normals[2] * w2).normalize_or_zero();
        let normal = if normal == Vec3::ZERO {
            geometric
        } else {
            normal
        };
        let offset_normal = if geometric.dot(normal) < 0.0 {
            -geometric
        } else {
            geometric
        };
        position.is_finite().then_some(ShadingPoint {
            position,
            normal,
            offset_normal,
        })
    }

    /// The point of `triangle` at atlas pixel coordinates `at` (outside the triangle's UV
    /// footprint it extrapolates). None where the triangle has no UV area.
    pub fn at_atlas_position(
        triangle: &SceneTriangle,
        atlas: AtlasSpec,
        at: Vec2,
    ) -> Option<ShadingPoint> {
        let size = Vec2::new(atlas.width as f32, atlas.height as f32);
        let [a, b, c] = triangle.atlas_uv.map(|uv| uv * size);
        // Barycentrics from signed areas: b_i = area(opposite sub-triangle) / area.
        let area = (b - a).perp_dot(c - a);
        if area == 0.0 {
            return None;
        }
        let w1 = (at - a).perp_dot(c - a) / area;
        let w2 = (b - a).perp_dot(at - a) / area;
        ShadingPoint::on_triangle(triangle, Vec3::new(1.0 - w1 - w2, w1, w2))
    }
}

#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    /// Unit vector from the point towards the light.
    pub direction: Vec3,
    /// Distance to the light sample; `f32::INFINITY` for directional lights.
    pub distance: f32,
    /// Unoccluded irradiance of this one sample, lux per channel.
    pub irradiance: Vec3,
}

pub enum SampledLight {
    Point {
        position: Vec3,
        emission: Vec3,
        range: Option<f32>,
    },
    Spot {
        position: Vec3,
        direction: Vec3,
        emission: Vec3,
        range: Option<f32>,
        cos_outer: f32,
        angle_scale: f32,
    },
    Directional {
        direction: Vec3,
        illuminance: Vec3,
        cos_radius: f32,
        samples: u32,
    },
    Area {
        triangles: Vec<EmitterTriangle>,
        cumulative_area: Vec<f32>,
        total_area: f32,
        samples: u32,
    },
}

/// One emitting triangle, prepared for sampling.
pub struct EmitterTriangle {
    pub p0: Vec3,
    pub edge1: Vec3,
    pub edge2: Vec3,
    /// Unit front-face normal (counter-clockwise winding).
    pub normal: Vec3,
    pub luminance: Vec3,
    pub double_sided: bool,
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
                let mut emitters = Vec::with_capacity(triangles.len());
                let mut cumulative_area = Vec::with_capacity(triangles.len());
                let mut total_area = 0.0f32;
                for &t in triangles {
                    let triangle = &scene.triangles[t as usize];
                    let [p0, p1, p2] = triangle.positions;
                    let cross = (p1 - p0).cross(p2 - p0);
                    let area = 0.5 * cross.length();
                    if area <= 0.0 || !area.is_finite() {
                        continue;
                    }
                    total_area += area;
                    cumulative_area.push(total_area);
                    emitters.push(EmitterTriangle {
                        p0,
                        edge1: p1 - p0,
                        edge2: p2 - p0,
                        normal: cross / (2.0 * area),
                        luminance: triangle.emission,
                        double_sided: triangle.double_sided,
                    });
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

    /// One sample. `min_distance` bounds the 1/d² singularity: distances below it count as it.
    pub fn sample_li(
        &self,
        point: &ShadingPoint,
        u: Vec2,
        min_distance: f32,
    ) -> Option<LightSample> {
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
                    irradiance: *illuminance * cos_theta,
                })
            }
            SampledLight::Area {
                triangles,
                cumulative_area,
                total_area,
                ..
            } => {
                // Pick a triangle with probability ∝ area, reusing u.x within its slice.
                let target = u.x * total_area;
                let index = cumulative_area
                    .partition_point(|&c| c <= target)
                    .min(triangles.len() - 1);
                let start = if index == 0 {
                    0.0
                } else {
                    cumulative_area[index - 1]
                };
                let slice = (cumulative_area[index] - start).max(f32::MIN_POSITIVE);
                let ux = ((target - start) / slice).clamp(0.0, 0.999_999_94);
                let emitter = &triangles[index];
                // Uniform point on the triangle: b1 = 1 − √ux, b2 = u.y·√ux.
                let root = ux.sqrt();
                let q = emitter.p0 + emitter.edge1 * (1.0 - root) + emitter.edge2 * (u.y * root);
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
                // E ≈ L · cos θ · cos θ_e / d² · A  (pdf 1/A for area-uniform sampling)
                let d = distance.max(min_distance);
                let irradiance =
                    emitter.luminance * (cos_theta * cos_emitter / (d * d) * total_area);
                Some(LightSample {
                    direction,
                    distance,
                    irradiance,
                })
            }
        }
    }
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
