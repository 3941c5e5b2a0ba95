//! The network's structure: activation, architecture, normalisation and weights.

use crate::LearnError;

/// The hidden layers' activation function.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    /// tanh(x) (the default: smooth, so the learned map is smooth, which suits the smooth
    /// pressure → shape map).
    #[default]
    Tanh,
    /// max(0, x).
    Relu,
    /// GELU, tanh approximation: ½x(1 + tanh(√(2/π)(x + 0.044715x³))) (as candle's `gelu`).
    Gelu,
    /// SiLU (swish): x·σ(x) = x / (1 + e⁻ˣ).
    Silu,
}

impl Activation {
    /// All activations.
    pub const ALL: [Activation; 4] = [
        Activation::Tanh,
        Activation::Relu,
        Activation::Gelu,
        Activation::Silu,
    ];

    /// The name in model files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Activation::Tanh => "tanh",
            Activation::Relu => "relu",
            Activation::Gelu => "gelu",
            Activation::Silu => "silu",
        }
    }

    /// The activation of `x`, in f64 (the [`crate::Predictor`]'s arithmetic). tanh is
    /// computed as `(e − 1)/(e + 1)` with `e = exp(2x)` (x clamped to ±20, where tanh is 1 to
    /// f64 precision): absolute error about 1e-16, at a third of the cost of `f64::tanh`.
    #[inline]
    pub fn apply(self, x: f64) -> f64 {
        match self {
            Activation::Tanh => fast_tanh(x),
            Activation::Relu => x.max(0.0),
            Activation::Gelu => {
                const SQRT_TWO_OVER_PI: f64 = 0.797_884_560_802_865_4;
                0.5 * x * (1.0 + fast_tanh(SQRT_TWO_OVER_PI * x * (1.0 + 0.044715 * x * x)))
            }
            Activation::Silu => x / (1.0 + (-x).exp()),
        }
    }

    /// The activation of `x` and its derivative there (ReLU's derivative taken as 0 at 0),
    /// consistent with [`Activation::apply`]: the value is the same number.
    #[inline]
    pub fn apply_with_slope(self, x: f64) -> (f64, f64) {
        match self {
            Activation::Tanh => {
                let t = fast_tanh(x);
                (t, 1.0 - t * t)
            }
            Activation::Relu => (x.max(0.0), if x > 0.0 { 1.0 } else { 0.0 }),
            Activation::Gelu => {
                const SQRT_TWO_OVER_PI: f64 = 0.797_884_560_802_865_4;
                let t = fast_tanh(SQRT_TWO_OVER_PI * x * (1.0 + 0.044715 * x * x));
                let dt = (1.0 - t * t) * SQRT_TWO_OVER_PI * (1.0 + 3.0 * 0.044715 * x * x);
                (0.5 * x * (1.0 + t), 0.5 * (1.0 + t) + 0.5 * x * dt)
            }
            Activation::Silu => {
                let sigma = 1.0 / (1.0 + (-x).exp());
                (x / (1.0 + (-x).exp()), sigma * (1.0 + x * (1.0 - sigma)))
            }
        }
    }

    /// [`Activation::apply_with_slope`] on every element of `xs` (in place) with the slopes into
    /// `slopes` (the same length); tanh and ReLU in SIMD lanes.
    #[inline(always)]
    pub(crate) fn apply_slice_with_slope(self, xs: &mut [f64], slopes: &mut [f64]) {
        match self {
            Activation::Tanh => {
                self.apply_slice(xs);
                slopes
                    .iter_mut()
                    .zip(xs.iter())
                    .for_each(|(s, t)| *s = 1.0 - t * t);
            }
            Activation::Relu => xs.iter_mut().zip(slopes.iter_mut()).for_each(|(x, s)| {
                *s = if *x > 0.0 { 1.0 } else { 0.0 };
                *x = x.max(0.0);
            }),
            other => xs.iter_mut().zip(slopes.iter_mut()).for_each(|(x, s)| {
                (*x, *s) = other.apply_with_slope(*x);
            }),
        }
    }

    /// [`Activation::apply`] on every element of `xs`, in place.
    #[inline(always)]
    pub(crate) fn apply_slice(self, xs: &mut [f64]) {
        // One loop per activation (the match outside), so each loop runs in SIMD lanes.
        match self {
            Activation::Tanh => xs.iter_mut().for_each(|x| *x = fast_tanh(*x)),
            other => xs.iter_mut().for_each(|x| *x = other.apply(*x)),
        }
    }

    pub(crate) fn tensor(
        self,
        x: &candle_core::Tensor,
    ) -> candle_core::Result<candle_core::Tensor> {
        match self {
            Activation::Tanh if x.dtype() == candle_core::DType::F64 => {
                x.contiguous()?.apply_op1(FastTanh)
            }
            Activation::Tanh => x.tanh(),
            Activation::Relu => x.relu(),
            Activation::Gelu => x.gelu(),
            Activation::Silu => x.silu(),
        }
    }
}

/// tanh on f64 tensors by [`fast_tanh`], the predictor's own (candle's calls the C library's,
/// three times slower, and most of a training iteration's time); its derivative 1 − tanh².
struct FastTanh;

impl candle_core::CustomOp1 for FastTanh {
    fn name(&self) -> &'static str {
        "fast-tanh"
    }

    fn cpu_fwd(
        &self,
        storage: &candle_core::CpuStorage,
        layout: &candle_core::Layout,
    ) -> candle_core::Result<(candle_core::CpuStorage, candle_core::Shape)> {
        let (Some((start, end)), candle_core::CpuStorage::F64(v)) =
            (layout.contiguous_offsets(), storage)
        else {
            candle_core::bail!("fast-tanh takes a contiguous f64 tensor");
        };
        let mut out = v[start..end].to_vec();
        Activation::Tanh.apply_slice(&mut out);
        Ok((candle_core::CpuStorage::F64(out), layout.shape().clone()))
    }

    fn bwd(
        &self,
        _arg: &candle_core::Tensor,
        res: &candle_core::Tensor,
        grad_res: &candle_core::Tensor,
    ) -> candle_core::Result<Option<candle_core::Tensor>> {
        Ok(Some(grad_res.mul(&res.sqr()?.affine(-1.0, 1.0)?)?))
    }
}

/// tanh(x) = (e − 1)/(e + 1), e = exp(2x), for |x| ≤ 20 (±1 beyond, exact in f64): absolute
/// error a few 1e-16 (the relative error grows near 0, where the absolute one is what a layer
/// sees). Branch-free (selects, [`exp_poly`]), so a loop over a slice runs in SIMD lanes.
#[inline(always)]
fn fast_tanh(x: f64) -> f64 {
    // `clamp` is two selects (NaN stays NaN).
    let e = exp_poly(2.0 * x.clamp(-20.0, 20.0));
    (e - 1.0) / (e + 1.0)
}

/// eˣ for |x| ≤ 40 without a library call: x = k ln 2 + r with k = round(x / ln 2) (the
/// 1.5·2⁵² rounding trick) and |r| ≤ ln 2 / 2 (Cody–Waite: ln 2 split so k·ln2_hi is exact),
/// eʳ by its Taylor series to r¹³ (remainder r¹⁴/14! < 5e-18), times 2ᵏ built in the exponent
/// bits. Relative error within a few ulp of `f64::exp` (tested).
#[inline(always)]
fn exp_poly(x: f64) -> f64 {
    const ROUND: f64 = 6_755_399_441_055_744.0; // 1.5 · 2⁵²
    const LN2_HI: f64 = 0.693_147_180_369_123_8; // ln 2 to 32 bits: k · LN2_HI exact for |k| < 2²⁰
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10; // ln 2 − LN2_HI
    let t = x * std::f64::consts::LOG2_E + ROUND;
    let k = t - ROUND;
    let r = (x - k * LN2_HI) - k * LN2_LO;
    // Horner on 1/n!, n = 13 … 0.
    const C: [f64; 14] = [
        1.0,
        1.0,
        1.0 / 2.0,
        1.0 / 6.0,
        1.0 / 24.0,
        1.0 / 120.0,
        1.0 / 720.0,
        1.0 / 5_040.0,
        1.0 / 40_320.0,
        1.0 / 362_880.0,
        1.0 / 3_628_800.0,
        1.0 / 39_916_800.0,
        1.0 / 479_001_600.0,
        1.0 / 6_227_020_800.0,
    ];
    let mut p = C[13];
    for &c in C[..13].iter().rev() {
        p = p * r + c;
    }
    // The low bits of t hold k (two's complement): (k + 1023) << 52 is 2ᵏ.
    let scale = f64::from_bits((t.to_bits() << 52).wrapping_add(1023 << 52));
    p * scale
}

impl std::fmt::Display for Activation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Activation {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Activation::ALL
            .into_iter()
            .find(|a| a.name() == s)
            .ok_or_else(|| {
                format!("unknown activation {s:?}; the activations are tanh, relu, gelu and silu")
            })
    }
}

/// The layer sizes of a multi-layer perceptron: `inputs → hidden[0] → … → outputs`, the
/// activation after every hidden layer, the output layer linear.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Architecture {
    /// Number of inputs.
    pub inputs: usize,
    /// Width of each hidden layer.
    pub hidden: Vec<usize>,
    /// Number of outputs.
    pub outputs: usize,
    /// The hidden layers' activation.
    pub activation: Activation,
}

impl Architecture {
    /// `(fan_in, fan_out)` of each linear layer, input to output.
    pub fn layer_shapes(&self) -> Vec<(usize, usize)> {
        let mut sizes = vec![self.inputs];
        sizes.extend(&self.hidden);
        sizes.push(self.outputs);
        sizes.windows(2).map(|w| (w[0], w[1])).collect()
    }

    /// Number of weights and biases.
    pub fn parameter_count(&self) -> usize {
        self.layer_shapes().iter().map(|(i, o)| (i + 1) * o).sum()
    }
}

/// Per-feature standardisation from the training set: the network sees
/// `(x − input_mean) / input_std` and predicts `(y − output_mean) / output_std`. A feature with
/// zero spread gets std 1 (so a constant input is mapped to 0 and a constant target is
/// reproduced exactly by the bias).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Normalisation {
    /// Mean of each input over the training rows (input units).
    pub input_mean: Vec<f64>,
    /// Standard deviation of each input (population; 1 where it is 0).
    pub input_std: Vec<f64>,
    /// Mean of each encoded target.
    pub output_mean: Vec<f64>,
    /// Standard deviation of each encoded target (population; 1 where it is 0).
    pub output_std: Vec<f64>,
    /// Smallest value of each input over the training rows (model version ≥ 2; empty for
    /// older models): with [`Normalisation::input_max`] the range a prediction stays inside.
    #[serde(default)]
    pub input_min: Vec<f64>,
    /// Largest value of each input over the training rows (model version ≥ 2).
    #[serde(default)]
    pub input_max: Vec<f64>,
}

impl Normalisation {
    /// The inputs of `x` outside the training range, as (index, value, min, max); empty when
    /// the model records no range (version 1). Within 2 % of the range's width beyond either
    /// end counts as inside: a sweep of N cases leaves about 1/(2N) of the width unsampled at
    /// each end (a Latin hypercube of 60 cases from 0 to 1 bar starts at ~3 mbar, and 0 is
    /// not an extrapolation). A constant input has no width: only its value (to 1e-9) is inside.
    pub fn out_of_range(&self, x: &[f64]) -> Vec<(usize, f64, f64, f64)> {
        x.iter()
            .zip(self.input_min.iter().zip(&self.input_max))
            .enumerate()
            .filter_map(|(i, (&v, (&lo, &hi)))| {
                let slack = 0.02 * (hi - lo) + 1e-9 * v.abs().max(lo.abs()).max(hi.abs());
                (v < lo - slack || v > hi + slack).then_some((i, v, lo, hi))
            })
            .collect()
    }
}

/// The smallest and largest value of each column over the rows `which`.
pub(crate) fn min_max(rows: &[f64], width: usize, which: &[usize]) -> (Vec<f64>, Vec<f64>) {
    let mut lo = vec![f64::INFINITY; width];
    let mut hi = vec![f64::NEG_INFINITY; width];
    for &r in which {
        for (j, &v) in rows[r * width..(r + 1) * width].iter().enumerate() {
            lo[j] = lo[j].min(v);
            hi[j] = hi[j].max(v);
        }
    }
    (lo, hi)
}

pub(crate) fn mean_std(rows: &[f64], width: usize, which: &[usize]) -> (Vec<f64>, Vec<f64>) {
    let n = which.len().max(1) as f64;
    let mut mean = vec![0.0; width];
    for &r in which {
        for (m, v) in mean.iter_mut().zip(&rows[r * width..(r + 1) * width]) {
            *m += v;
        }
    }
    mean.iter_mut().for_each(|m| *m /= n);
    let mut var = vec![0.0; width];
    for &r in which {
        for ((s, v), m) in var
            .iter_mut()
            .zip(&rows[r * width..(r + 1) * width])
            .zip(&mean)
        {
            *s += (v - m) * (v - m);
        }
    }
    let std = var
        .iter()
        .zip(&mean)
        .map(|(s, m)| {
            let sd = (s / n).sqrt();
            // A spread at rounding level of the mean is no spread.
            if sd > 1e-12 * m.abs() && sd > 0.0 && sd.is_finite() {
                sd
            } else {
                1.0
            }
        })
        .collect();
    (mean, std)
}

impl Normalisation {
    pub(crate) fn check(&self, arch: &Architecture) -> Result<(), LearnError> {
        let ok = |v: &[f64], n: usize, positive: bool| {
            v.len() == n && v.iter().all(|x| x.is_finite() && (!positive || *x > 0.0))
        };
        if !(ok(&self.input_mean, arch.inputs, false)
            && ok(&self.input_std, arch.inputs, true)
            && ok(&self.output_mean, arch.outputs, false)
            && ok(&self.output_std, arch.outputs, true))
        {
            return Err(LearnError::ModelFile(format!(
                "the normalisation does not match the architecture ({} inputs, {} outputs) or has \
                 a non-finite or non-positive value",
                arch.inputs, arch.outputs
            )));
        }
        Ok(())
    }
}

/// The weights of one linear layer `y = W x + b`, in f32 (the training precision).
#[derive(Clone, Debug, PartialEq)]
pub struct LayerWeights {
    /// Fan-in.
    pub inputs: usize,
    /// Fan-out.
    pub outputs: usize,
    /// W, row-major `outputs × inputs` (the PyTorch / candle `Linear` layout).
    pub weight: Vec<f32>,
    /// b, `outputs` values.
    pub bias: Vec<f32>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_training_tanh_is_the_predictors_and_its_gradient_is_exact() {
        use candle_core::{Device, Tensor, Var};
        let xs: Vec<f64> = (-50..50).map(|i| i as f64 * 0.13).collect();
        let v = Var::from_tensor(&Tensor::new(xs.as_slice(), &Device::Cpu).unwrap()).unwrap();
        let y = Activation::Tanh.tensor(v.as_tensor()).unwrap();
        let got = y.to_vec1::<f64>().unwrap();
        let grads = y.sum_all().unwrap().backward().unwrap();
        let slopes = grads.get(v.as_tensor()).unwrap().to_vec1::<f64>().unwrap();
        for ((x, t), s) in xs.iter().zip(&got).zip(&slopes) {
            assert_eq!(*t, fast_tanh(*x), "x = {x}");
            assert!(
                (s - (1.0 - x.tanh().powi(2))).abs() < 1e-15,
                "x = {x}: slope {s}"
            );
        }
    }

    #[test]
    fn fast_tanh_matches_tanh() {
        let mut worst: f64 = 0.0;
        for i in -400_000..=400_000 {
            let x = i as f64 * 1e-4;
            worst = worst.max((fast_tanh(x) - x.tanh()).abs());
        }
        assert!(worst < 1e-15, "largest absolute error {worst:e}");
        assert_eq!(fast_tanh(1e300), 1.0);
        assert_eq!(fast_tanh(-1e300), -1.0);
        assert_eq!(fast_tanh(0.0), 0.0);
        assert!(fast_tanh(f64::NAN).is_nan());
        // The slice form (what the predictor runs) is the scalar form element by element.
        let mut xs: Vec<f64> = (-3000..3000).map(|i| i as f64 * 7.3e-3).collect();
        let expected: Vec<f64> = xs.iter().map(|&x| fast_tanh(x)).collect();
        Activation::Tanh.apply_slice(&mut xs);
        assert_eq!(xs, expected);
    }

    #[test]
    fn exp_poly_matches_exp_to_a_few_ulp() {
        let mut worst: f64 = 0.0;
        for i in -400_000..=400_000 {
            let x = i as f64 * 1e-4;
            let (got, want) = (exp_poly(x), x.exp());
            worst = worst.max(((got - want) / want).abs());
        }
        assert!(
            worst < 4.0 * f64::EPSILON,
            "largest relative error {worst:e}"
        );
        assert_eq!(exp_poly(0.0), 1.0);
        assert!(exp_poly(f64::NAN).is_nan());
    }
}
