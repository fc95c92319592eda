//! Progress bars on stderr: the one bake bar (`bake` shows it at once, `serve` only once a
//! bake actually starts) and the eval bar.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Units are tiles of direct light, then as many again for bounced light's cells
/// (`bake::progress_units`).
const BAKE_TEMPLATE: &str = "baking {bar:40} {pos}/{len}  {elapsed} (eta {eta})";
const EVAL_TEMPLATE: &str = "eval {bar:30} {pos}/{len} {elapsed_precise} {wide_msg}";

fn styled(bar: ProgressBar, template: &str) -> ProgressBar {
    bar.set_style(
        ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// A bake bar over `units` (`bake::progress_units`), drawn from the start.
pub fn bake_bar(units: u64) -> ProgressBar {
    styled(ProgressBar::new(units), BAKE_TEMPLATE)
}

/// A bake bar that stays hidden until `show_and_inc` is first called (a reused bake shows
/// nothing).
pub fn hidden_bake_bar() -> ProgressBar {
    styled(ProgressBar::hidden(), BAKE_TEMPLATE)
}

/// Counts `units` more of the bake, drawing `bar` on stderr from the first call on.
pub fn show_and_inc(bar: &ProgressBar, units: u64) {
    if bar.is_hidden() {
        bar.set_draw_target(ProgressDrawTarget::stderr());
    }
    bar.inc(units)
}

/// The eval bar: its length and message are set as the steps go.
pub fn eval_bar() -> ProgressBar {
    styled(ProgressBar::new(0), EVAL_TEMPLATE)
}
