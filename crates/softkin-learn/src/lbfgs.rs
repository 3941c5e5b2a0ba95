//! Full-batch L-BFGS over candle variables (Nocedal & Wright, *Numerical Optimization*, 2nd
//! ed., Algorithm 7.4 and 7.5): the two-loop recursion on the last [`HISTORY`] steps, a
//! backtracking line search to the Armijo condition (c₁ = 1e-4), and curvature pairs kept only
//! where sᵀy > 0, so that the inverse-Hessian estimate stays positive definite.

use candle_core::{Tensor, Var};
use std::collections::VecDeque;

/// Curvature pairs kept.
const HISTORY: usize = 50;
/// Armijo's sufficient-decrease constant c₁.
const ARMIJO: f64 = 1e-4;
/// Halvings of the step before the line search gives up.
const MAX_HALVINGS: usize = 40;

/// How an iteration ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Step {
    /// A step was taken; the objective there.
    Taken(f64),
    /// No step along the quasi-Newton or the steepest-descent direction lowers the objective:
    /// a minimum to the objective's rounding.
    Stalled,
}

/// The optimiser's state: the variables' current point, objective and gradient, and the
/// curvature pairs (s, y, 1/sᵀy).
pub(crate) struct Lbfgs {
    x: Vec<f64>,
    f: f64,
    g: Vec<f64>,
    pairs: VecDeque<(Vec<f64>, Vec<f64>, f64)>,
}

/// The variables' values, flattened in order.
fn flatten(vars: &[Var]) -> candle_core::Result<Vec<f64>> {
    let mut x = Vec::new();
    for v in vars {
        x.extend(v.as_tensor().flatten_all()?.to_vec1::<f64>()?);
    }
    Ok(x)
}

/// Set the variables from the flattened values `x`.
fn assign(vars: &[Var], x: &[f64]) -> candle_core::Result<()> {
    let mut at = 0;
    for v in vars {
        let n = v.as_tensor().elem_count();
        let t = Tensor::from_slice(
            &x[at..at + n],
            v.as_tensor().shape(),
            v.as_tensor().device(),
        )?;
        v.set(&t)?;
        at += n;
    }
    Ok(())
}

/// The objective `f` at the variables' current values and its gradient, flattened.
fn value_and_gradient(
    vars: &[Var],
    f: &mut impl FnMut() -> candle_core::Result<Tensor>,
) -> candle_core::Result<(f64, Vec<f64>)> {
    let loss = f()?;
    let grads = loss.backward()?;
    let mut g = Vec::new();
    for v in vars {
        match grads.get(v.as_tensor()) {
            Some(d) => g.extend(d.flatten_all()?.to_vec1::<f64>()?),
            None => g.extend(std::iter::repeat_n(0.0, v.as_tensor().elem_count())),
        }
    }
    Ok((loss.to_scalar::<f64>()?, g))
}

/// aᵀb, in eight partial sums (so that the loop runs in SIMD lanes: one running sum would
/// have to add in order).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut lanes = [0.0; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            lanes[k] += x[k] * y[k];
        }
    }
    lanes.iter().sum::<f64>() + tail
}

impl Lbfgs {
    /// Start at the variables' current values.
    pub(crate) fn new(
        vars: &[Var],
        f: &mut impl FnMut() -> candle_core::Result<Tensor>,
    ) -> candle_core::Result<Lbfgs> {
        let x = flatten(vars)?;
        let (fx, g) = value_and_gradient(vars, f)?;
        Ok(Lbfgs {
            x,
            f: fx,
            g,
            pairs: VecDeque::with_capacity(HISTORY),
        })
    }

    /// The objective at the current point.
    #[cfg(test)]
    pub(crate) fn value(&self) -> f64 {
        self.f
    }

    /// The search direction −H·g by the two-loop recursion.
    fn direction(&self) -> Vec<f64> {
        let mut q = self.g.clone();
        let mut alphas = Vec::with_capacity(self.pairs.len());
        for (s, y, rho) in self.pairs.iter().rev() {
            let a = rho * dot(s, &q);
            q.iter_mut().zip(y).for_each(|(q, y)| *q -= a * y);
            alphas.push(a);
        }
        if let Some((s, y, _)) = self.pairs.back() {
            let gamma = dot(s, y) / dot(y, y);
            q.iter_mut().for_each(|q| *q *= gamma);
        }
        for ((s, y, rho), a) in self.pairs.iter().zip(alphas.iter().rev()) {
            let b = rho * dot(y, &q);
            q.iter_mut().zip(s).for_each(|(q, s)| *q += (a - b) * s);
        }
        q.iter_mut().for_each(|q| *q = -*q);
        q
    }

    /// One iteration: a direction, a line search along it (the steepest descent if the
    /// quasi-Newton direction fails), the new curvature pair. The variables hold the new point
    /// afterwards (or the old one when stalled).
    pub(crate) fn iterate(
        &mut self,
        vars: &[Var],
        f: &mut impl FnMut() -> candle_core::Result<Tensor>,
    ) -> candle_core::Result<Step> {
        for attempt in 0..2 {
            let (d, mut t) = if attempt == 0 && !self.pairs.is_empty() {
                (self.direction(), 1.0)
            } else {
                let d: Vec<f64> = self.g.iter().map(|g| -g).collect();
                let g1: f64 = self.g.iter().map(|g| g.abs()).sum();
                (d, (1.0 / g1.max(f64::MIN_POSITIVE)).min(1.0))
            };
            let slope = dot(&self.g, &d);
            if slope.is_nan() || slope >= 0.0 {
                self.pairs.clear();
                continue;
            }
            let mut trial = vec![0.0; self.x.len()];
            for _ in 0..MAX_HALVINGS {
                trial
                    .iter_mut()
                    .zip(self.x.iter().zip(&d))
                    .for_each(|(x, (x0, d))| *x = x0 + t * d);
                assign(vars, &trial)?;
                let (ft, gt) = value_and_gradient(vars, f)?;
                if ft.is_finite() && ft <= self.f + ARMIJO * t * slope {
                    let s: Vec<f64> = d.iter().map(|d| t * d).collect();
                    let y: Vec<f64> = gt.iter().zip(&self.g).map(|(a, b)| a - b).collect();
                    let sy = dot(&s, &y);
                    if sy > 1e-12 * dot(&s, &s).sqrt() * dot(&y, &y).sqrt() {
                        if self.pairs.len() == HISTORY {
                            self.pairs.pop_front();
                        }
                        self.pairs.push_back((s, y, 1.0 / sy));
                    }
                    self.x = trial;
                    self.f = ft;
                    self.g = gt;
                    return Ok(Step::Taken(ft));
                }
                t *= 0.5;
            }
            self.pairs.clear();
        }
        assign(vars, &self.x)?;
        Ok(Step::Stalled)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{DType, Device};

    /// The Rosenbrock function's minimum (1, 1) from (−1.2, 1), the classic test of a
    /// quasi-Newton method: reached to 1e-6 in well under 100 iterations.
    #[test]
    fn finds_the_rosenbrock_minimum() {
        let v = Var::from_tensor(&Tensor::new(&[-1.2f64, 1.0], &Device::Cpu).unwrap()).unwrap();
        let vars = [v.clone()];
        let mut f = || {
            let x = v.as_tensor().narrow(0, 0, 1)?;
            let y = v.as_tensor().narrow(0, 1, 1)?;
            let a = (x.ones_like()? - &x)?.sqr()?;
            let b = ((y - x.sqr()?)?.sqr()? * 100.0)?;
            (a + b)?.sum_all()
        };
        let mut opt = Lbfgs::new(&vars, &mut f).unwrap();
        let mut iterations = 0;
        while iterations < 100 {
            iterations += 1;
            if opt.iterate(&vars, &mut f).unwrap() == Step::Stalled || opt.value() < 1e-16 {
                break;
            }
        }
        let x = v
            .as_tensor()
            .to_dtype(DType::F64)
            .unwrap()
            .to_vec1::<f64>()
            .unwrap();
        assert!(
            (x[0] - 1.0).abs() < 1e-6 && (x[1] - 1.0).abs() < 1e-6,
            "wanted (1, 1), got {x:?} after {iterations} iterations"
        );
        assert!(iterations < 100, "{iterations} iterations");
    }
}
