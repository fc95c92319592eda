//! Sampling a discrete distribution given by its cumulative weights: which light, which
//! emitting triangle, which texel-sized piece of it a sample goes to, with one random number
//! serving both the choice and the sample within it.

/// Picks an index from cumulative weights with `x` ∈ [0,1), and returns x rescaled to [0,1)
/// within the picked slice (so one random number serves both choices).
pub(crate) fn pick(cumulative: &[f64], x: f64) -> Option<(usize, f64, f64)> {
    let total = *cumulative.last()?;
    let target = x * total;
    let index = cumulative
        .partition_point(|&c| c <= target)
        .min(cumulative.len() - 1);
    let start = if index == 0 {
        0.0
    } else {
        cumulative[index - 1]
    };
    let weight = cumulative[index] - start;
    if weight <= 0.0 {
        return None;
    }
    let rescaled = ((target - start) / weight).clamp(0.0, 1.0 - f64::EPSILON);
    Some((index, rescaled, weight / total))
}
