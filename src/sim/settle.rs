//! The noise floor. With noisy images or a wrong model, ‖e‖ stops falling
//! well above any small `tol` (the paper's §IV: the task is realised, the
//! error does not vanish). A run whose budget runs out is `settled` when
//!
//! ```text
//! median(‖e‖ over the last W iterations) ≥ (1 − δ) · median(‖e‖ over the W before)
//! ```
//!
//! with W = [`SETTLE_WINDOW`] and δ = [`SETTLE_DROP`]: over its last W
//! iterations the error's running level fell by less than δ. Medians, so
//! that the noise's spikes do not decide. A run shorter than 2W, or one
//! whose error is still falling, ends `max-iterations`.

/// W: iterations per window of the rule.
pub const SETTLE_WINDOW: usize = 50;
/// δ: the smallest relative drop of the median that still counts as
/// falling: 30% in 50 iterations, 0.7% per iteration. On the geometry
/// paper variants (2 px² noise, 10% model error) the floor's 50-iteration
/// median wanders by up to 26% between windows after iteration 200; a
/// run converging at the law's λ = 0.1 falls by 99% per window.
pub const SETTLE_DROP: f64 = 0.3;

use crate::finite::median;

/// The floor, the median ‖e‖ of the last [`SETTLE_WINDOW`] iterations,
/// when `e_norms` (one per iteration, in order) has settled by the rule of
/// this module; `None` when it has not, is too short, or holds a NaN.
pub fn settled_floor(e_norms: &[f64]) -> Option<f64> {
    let n = e_norms.len();
    if n < 2 * SETTLE_WINDOW {
        return None;
    }
    let last = median(&e_norms[n - SETTLE_WINDOW..])?;
    let before = median(&e_norms[n - 2 * SETTLE_WINDOW..n - SETTLE_WINDOW])?;
    (last >= (1.0 - SETTLE_DROP) * before).then_some(last)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic stand-in for noise: values in [−1, 1).
    fn jitter(i: usize) -> f64 {
        (((i * 7919 + 13) % 1000) as f64) / 500.0 - 1.0
    }

    #[test]
    fn a_floor_with_noise_settles_at_its_median() {
        // Exponential decay onto a floor of 0.1 with ±30% noise.
        let e: Vec<f64> = (0..300)
            .map(|i| 2.0 * (-0.1 * i as f64).exp() + 0.1 * (1.0 + 0.3 * jitter(i)))
            .collect();
        let floor = settled_floor(&e).unwrap();
        assert!((floor - 0.1).abs() < 0.01, "{floor}");
    }

    #[test]
    fn an_error_still_falling_is_not_settled() {
        // 1% per iteration: the last window's median is 0.61 of the one
        // before, below 1 − δ = 0.7.
        let e: Vec<f64> = (0..300).map(|i| (-0.01 * i as f64).exp()).collect();
        assert_eq!(settled_floor(&e), None);
        // ... and with noise on it.
        let noisy: Vec<f64> = e
            .iter()
            .enumerate()
            .map(|(i, v)| v * (1.0 + 0.2 * jitter(i)))
            .collect();
        assert_eq!(settled_floor(&noisy), None);
    }

    #[test]
    fn the_rule_sits_at_a_drop_of_delta() {
        // A geometric fall by a factor q per window: settled exactly when
        // q ≥ 1 − δ.
        for (q, settles) in [
            (0.5, false),
            (0.69, false),
            (0.71, true),
            (1.0, true),
            (1.2, true),
        ] {
            let rate = f64::powf(q, 1.0 / SETTLE_WINDOW as f64);
            let e: Vec<f64> = (0..200).map(|i| rate.powi(i)).collect();
            assert_eq!(settled_floor(&e).is_some(), settles, "q = {q}");
        }
    }

    #[test]
    fn short_runs_and_nan_never_settle() {
        assert_eq!(settled_floor(&[0.1; 2 * SETTLE_WINDOW - 1]), None);
        assert!(settled_floor(&[0.1; 2 * SETTLE_WINDOW]).is_some());
        let mut e = vec![0.1; 200];
        e[190] = f64::NAN;
        assert_eq!(settled_floor(&e), None);
        e[190] = 0.1;
        e[120] = f64::NAN;
        assert_eq!(settled_floor(&e), None);
        assert_eq!(settled_floor(&[]), None);
    }
}
