//! Equal error: for each Cycles point, the time relight needs for the same error, on the front
//! of its whole sweep (`pareto_front`) and on the service's own curve, interpolated in log–log
//! between the two neighbours that bracket it (`time_at_error`).

use super::comparison::{CurvePoint, EqualError};

/// Cycles' point `point` (at `samples`) against relight's `front` (`pareto_front`) and the
/// service's own curve `service`.
pub(super) fn equal_error(
    point: &CurvePoint,
    samples: u32,
    front: &[CurvePoint],
    service: &[CurvePoint],
) -> EqualError {
    let relight_seconds = time_at_error(front, point.rel_rmse);
    let service_seconds = time_at_error(service, point.rel_rmse);
    EqualError {
        cycles_samples: samples,
        rel_rmse: point.rel_rmse,
        cycles_seconds: point.seconds,
        relight_seconds,
        speed_up: relight_seconds.map(|t| point.seconds / t),
        relight_settings: bracket(front, point.rel_rmse)
            .map(|(a, b)| (a.label.clone(), b.label.clone())),
        service_seconds,
        service_speed_up: service_seconds.map(|t| point.seconds / t),
        fastest_is_better: front
            .first()
            .filter(|fastest| fastest.rel_rmse < point.rel_rmse)
            .map(|fastest| (fastest.label.clone(), point.seconds / fastest.seconds)),
    }
}

/// The fastest of relight's settings for each error: every sweep point (labelled "n×n
/// sub-texel, a area") in order of time, keeping those with less error than every faster one.
/// Time then falls with error along it, as `time_at_error` needs.
pub fn pareto_front(sweep: &[(u32, Vec<CurvePoint>)]) -> Vec<CurvePoint> {
    let mut all: Vec<CurvePoint> = sweep
        .iter()
        .flat_map(|(n, points)| {
            points.iter().map(move |p| CurvePoint {
                label: format!("{n}×{n} sub-texel, {} area", p.label),
                ..p.clone()
            })
        })
        .filter(|p| p.seconds > 0.0 && p.rel_rmse.is_finite())
        .collect();
    all.sort_by(|a, b| a.seconds.total_cmp(&b.seconds));
    let mut front: Vec<CurvePoint> = Vec::new();
    for point in all {
        if front
            .last()
            .is_none_or(|last| point.rel_rmse < last.rel_rmse)
        {
            front.push(point);
        }
    }
    front
}

/// The first two neighbours of a curve, both timed, whose errors bracket `target`.
fn bracket(curve: &[CurvePoint], target: f64) -> Option<(&CurvePoint, &CurvePoint)> {
    curve.windows(2).find_map(|pair| {
        let (a, b) = (&pair[0], &pair[1]);
        let (high, low) = (a.rel_rmse.max(b.rel_rmse), a.rel_rmse.min(b.rel_rmse));
        (target <= high && target >= low && a.seconds > 0.0 && b.seconds > 0.0).then_some((a, b))
    })
}

/// The time a curve (points in order of increasing samples) needs for error `target`:
/// log–log interpolation between the two points around it, log t = log t₀ + (log e − log e₀) ·
/// (log t₁ − log t₀) / (log e₁ − log e₀). None when no two neighbours bracket it.
pub fn time_at_error(curve: &[CurvePoint], target: f64) -> Option<f64> {
    if target <= 0.0 || target.is_nan() {
        return None;
    }
    let (a, b) = bracket(curve, target)?;
    if a.rel_rmse == b.rel_rmse {
        return Some(a.seconds.min(b.seconds));
    }
    let s = (target.ln() - a.rel_rmse.ln()) / (b.rel_rmse.ln() - a.rel_rmse.ln());
    Some((a.seconds.ln() + s * (b.seconds.ln() - a.seconds.ln())).exp())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(seconds: f64, rel_rmse: f64) -> CurvePoint {
        CurvePoint {
            label: String::new(),
            seconds,
            rel_rmse,
            ratio_of_means: 1.0,
        }
    }

    #[test]
    fn equal_error_interpolates_in_log_log_and_refuses_to_extrapolate() {
        // Error ∝ t^−½: 0.04 at 1 s, 0.02 at 4 s; 0.02·√2 is reached at 2 s.
        let curve = [point(1.0, 0.04), point(4.0, 0.02), point(16.0, 0.01)];
        let t = time_at_error(&curve, 0.02 * 2f64.sqrt()).expect("bracketed");
        assert!((t - 2.0).abs() < 1e-9, "{t}");
        let end = time_at_error(&curve, 0.01).expect("the last point");
        assert!((end - 16.0).abs() < 1e-9, "{end}");
        assert_eq!(time_at_error(&curve, 0.005), None);
        assert_eq!(time_at_error(&curve, 0.08), None);
        assert_eq!(time_at_error(&[], 0.02), None);
    }

    #[test]
    fn the_front_keeps_the_fastest_setting_for_each_error() {
        let sweep = vec![
            (
                1,
                vec![point(1.0, 0.10), point(2.0, 0.08), point(4.0, 0.07)],
            ),
            (
                2,
                vec![point(1.5, 0.06), point(3.0, 0.04), point(6.0, 0.03)],
            ),
        ];
        let front = pareto_front(&sweep);
        let seconds: Vec<f64> = front.iter().map(|p| p.seconds).collect();
        // 2 s and 4 s on one sub-texel sample are beaten by 1.5 s on four.
        assert_eq!(seconds, [1.0, 1.5, 3.0, 6.0]);
        assert_eq!(front[1].label, "2×2 sub-texel,  area");
        let t = time_at_error(&front, 0.05).expect("on the front");
        let bracketed = equal_error(&point(10.0, 0.05), 64, &front, &sweep[1].1);
        assert_eq!(bracketed.relight_seconds, Some(t));
        assert!((bracketed.speed_up.expect("a speed-up") - 10.0 / t).abs() < 1e-12);
        assert_eq!(bracketed.fastest_is_better, None);
        // Cycles noisier than relight's fastest point: no bracket, a bound from below.
        let noisy = equal_error(&point(5.0, 0.5), 16, &front, &sweep[1].1);
        assert_eq!(noisy.speed_up, None);
        let (label, bound) = noisy.fastest_is_better.expect("a bound");
        assert_eq!((label.as_str(), bound), ("1×1 sub-texel,  area", 5.0));
        assert!(t > 1.5 && t < 3.0, "{t}");
    }
}
