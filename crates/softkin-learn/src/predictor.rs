//! The plain forward function for control loops: f64 weights, SIMD layers, no allocation per
//! call.

use crate::encoding::decode;
use crate::{Activation, LearnError, TrainedModel};
use softkin::{Configuration, Model, Params};

/// A trained network as plain f64 weights with preallocated scratch buffers: the forward
/// function for control loops.
///
/// [`Predictor::predict`] standardises the inputs, runs the layers (`h ← act(W h + b)`, the last
/// layer linear), de-standardises the outputs and decodes them to a configuration
/// ([`crate::encoding::decode`]). It allocates nothing per call (a test counts allocations), and
/// takes about 1 µs for a 3→64→64→8 tanh network (see `BENCHMARKS.md`): the layers run across
/// outputs in SIMD lanes (AVX2 code when the CPU has it, chosen at run time), tanh without a
/// library call. Its outputs differ from candle's f32 forward pass by f32 rounding only; the
/// AVX2 and baseline code sum in the same order without fused multiply-adds, so every predictor
/// of a model gives bit-identical outputs on any x86-64 machine.
///
/// ```
/// # use softkin_learn::{fit, TrainParams, TrainingSet};
/// let x: Vec<Vec<f64>> = (0..40).map(|i| vec![i as f64 / 40.0]).collect();
/// let y: Vec<Vec<f64>> = x.iter().map(|x| vec![2.0 * x[0] + 1.0]).collect();
/// let set = TrainingSet::new(&x, &y)?;
/// let params = TrainParams { hidden: vec![8], epochs: 300, batch_size: 8, ..TrainParams::default() };
/// let model = fit(&set, &params)?;
/// let mut p = model.predictor();
/// let y = p.predict_raw(&[0.5])?[0];
/// assert!((y - 2.0).abs() < 0.05, "{y}");
/// assert!(p.predict_raw(&[0.5, 1.0]).is_err()); // wrong input length: an error, not a panic
/// # Ok::<(), softkin_learn::LearnError>(())
/// ```
#[derive(Clone, Debug)]
pub struct Predictor {
    model: Option<Model>,
    names: Vec<String>,
    activation: Activation,
    layers: Vec<Dense>,
    /// Whether the CPU runs AVX2 (checked once): the same kernel compiled for it, same order of
    /// operations, so the outputs are bit-identical to the baseline path.
    avx2: bool,
    input_mean: Vec<f64>,
    input_std: Vec<f64>,
    output_mean: Vec<f64>,
    output_std: Vec<f64>,
    /// `buffers[0]` the standardised input, `buffers[i + 1]` the output of layer i.
    buffers: Vec<Vec<f64>>,
    /// `tangents[i]`: the derivatives of `buffers[i]` with respect to the raw inputs, input k's
    /// row at `k · width` (forward-mode differentiation, [`Predictor::predict_raw_with_jacobian`]).
    tangents: Vec<Vec<f64>>,
    /// The activation's slopes of one layer (the widest layer's length).
    slopes: Vec<f64>,
    output: Vec<f64>,
}

/// One dense layer stored input-major: row k (contiguous) holds the weights from input k to
/// every output, so `out = b + Σₖ h[k]·rowₖ` streams through memory and runs across outputs in
/// SIMD lanes, each output summed in the same order (bias, then k = 0, 1, …) in every code path.
#[derive(Clone, Debug)]
struct Dense {
    outputs: usize,
    /// `inputs × outputs`, row-major.
    weights: Vec<f64>,
    bias: Vec<f64>,
}

/// `out[c..c + B] = b + Σₖ h[k]·w[k][c..c + B]` with the B sums held in registers (without the
/// bias b when `bias` is false: the layer's linear part, which carries derivatives).
#[inline(always)]
fn affine_block<const B: usize>(dense: &Dense, h: &[f64], c: usize, out: &mut [f64], bias: bool) {
    let mut acc: [f64; B] = if bias {
        dense.bias[c..c + B]
            .try_into()
            .expect("block inside the layer")
    } else {
        [0.0; B]
    };
    for (row, &hk) in dense.weights.chunks_exact(dense.outputs).zip(h) {
        let row: &[f64; B] = row[c..c + B].try_into().expect("block inside the row");
        for j in 0..B {
            acc[j] += hk * row[j];
        }
    }
    out[c..c + B].copy_from_slice(&acc);
}

/// `out = act(b + Wh)` (no activation when `act` is `None`; `Wh` alone when `bias` is false), in
/// blocks of 16, 8, 4 and single outputs.
#[inline(always)]
fn layer(dense: &Dense, h: &[f64], out: &mut [f64], act: Option<Activation>, bias: bool) {
    let n = dense.outputs;
    let mut c = 0;
    while c + 16 <= n {
        affine_block::<16>(dense, h, c, out, bias);
        c += 16;
    }
    if c + 8 <= n {
        affine_block::<8>(dense, h, c, out, bias);
        c += 8;
    }
    if c + 4 <= n {
        affine_block::<4>(dense, h, c, out, bias);
        c += 4;
    }
    while c < n {
        affine_block::<1>(dense, h, c, out, bias);
        c += 1;
    }
    if let Some(act) = act {
        act.apply_slice(out);
    }
}

/// [`layer`] compiled for AVX2. The invariant is that no `a * b + c` is fused into an FMA (Rust
/// never contracts floating-point operations, and this code calls no `mul_add`), so the
/// results are bit-identical to the baseline path's.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn layer_avx2(
    dense: &Dense,
    h: &[f64],
    out: &mut [f64],
    act: Option<Activation>,
    bias: bool,
) {
    layer(dense, h, out, act, bias)
}

/// [`layer`] in the AVX2 code when `avx2` is set (the CPU has it), else the baseline code.
#[inline(always)]
fn run_layer(
    avx2: bool,
    dense: &Dense,
    h: &[f64],
    out: &mut [f64],
    act: Option<Activation>,
    bias: bool,
) {
    #[cfg(target_arch = "x86_64")]
    if avx2 {
        // SAFETY: `avx2` is true only when the CPU reported AVX2 support.
        unsafe { layer_avx2(dense, h, out, act, bias) }
    } else {
        layer(dense, h, out, act, bias)
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = avx2;
        layer(dense, h, out, act, bias);
    }
}

impl Predictor {
    /// The predictor of a trained model (weights converted f32 → f64 exactly).
    pub fn new(model: &TrainedModel) -> Predictor {
        let meta = model.metadata();
        let norm = &meta.normalisation;
        // candle's layout: weight[o · inputs + i] is W[o][i]; stored here input-major.
        let layers: Vec<Dense> = model
            .layers()
            .iter()
            .map(|l| Dense {
                outputs: l.outputs,
                weights: (0..l.inputs * l.outputs)
                    .map(|n| l.weight[(n % l.outputs) * l.inputs + n / l.outputs] as f64)
                    .collect(),
                bias: l.bias.iter().map(|&b| b as f64).collect(),
            })
            .collect();
        let mut buffers = vec![vec![0.0; meta.architecture.inputs]];
        buffers.extend(layers.iter().map(|l| vec![0.0; l.outputs]));
        let n_in = meta.architecture.inputs;
        let tangents = buffers.iter().map(|b| vec![0.0; n_in * b.len()]).collect();
        let slopes = vec![0.0; layers.iter().map(|l| l.outputs).max().unwrap_or(0)];
        #[cfg(target_arch = "x86_64")]
        let avx2 = std::arch::is_x86_feature_detected!("avx2");
        #[cfg(not(target_arch = "x86_64"))]
        let avx2 = false;
        Predictor {
            model: meta.representation,
            names: meta.inputs.names.clone(),
            activation: meta.architecture.activation,
            layers,
            avx2,
            input_mean: norm.input_mean.clone(),
            input_std: norm.input_std.clone(),
            output_mean: norm.output_mean.clone(),
            output_std: norm.output_std.clone(),
            buffers,
            tangents,
            slopes,
            output: vec![0.0; meta.architecture.outputs],
        }
    }

    /// Runs the layers on `buffers[0]` (AVX2 code when the CPU has it): an affine map, then
    /// the activation on every hidden layer.
    fn forward(&mut self) {
        let last = self.layers.len() - 1;
        for (i, dense) in self.layers.iter().enumerate() {
            let (done, rest) = self.buffers.split_at_mut(i + 1);
            let (h, out) = (done[i].as_slice(), rest[0].as_mut_slice());
            let act = (i < last).then_some(self.activation);
            run_layer(self.avx2, dense, h, out, act, true);
        }
    }

    /// Number of inputs the predictor takes.
    pub fn input_len(&self) -> usize {
        self.input_mean.len()
    }

    /// Number of (encoded) outputs.
    pub fn output_len(&self) -> usize {
        self.output.len()
    }

    /// The representation predicted; `None` for a plain regression.
    pub fn representation(&self) -> Option<Model> {
        self.model
    }

    /// Ok when `inputs` has the model's length and only finite values.
    fn check_inputs(&self, inputs: &[f64]) -> Result<(), LearnError> {
        if inputs.len() != self.input_len() {
            return Err(LearnError::InputLength {
                expected: self.input_len(),
                names: self.names.join(", "),
                got: inputs.len(),
            });
        }
        if let Some((index, &value)) = inputs.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(LearnError::NonFiniteInput {
                index,
                name: self.names[index].clone(),
                value,
            });
        }
        Ok(())
    }

    /// Standardises `inputs` into the first buffer.
    fn standardise(&mut self, inputs: &[f64]) {
        for (j, x) in self.buffers[0].iter_mut().enumerate() {
            *x = (inputs[j] - self.input_mean[j]) / self.input_std[j];
        }
    }

    /// De-standardises the last layer's output into `output`.
    fn destandardise(&mut self) {
        let y = &self.buffers[self.layers.len()];
        for (j, o) in self.output.iter_mut().enumerate() {
            *o = y[j] * self.output_std[j] + self.output_mean[j];
        }
    }

    /// The raw network outputs for `inputs`, de-standardised (encoded targets for a
    /// representation, see [`crate::encoding`]). Errors when `inputs` has the wrong length or a
    /// value that is not finite. Allocates nothing.
    pub fn predict_raw(&mut self, inputs: &[f64]) -> Result<&[f64], LearnError> {
        self.check_inputs(inputs)?;
        self.standardise(inputs);
        self.forward();
        self.destandardise();
        Ok(&self.output)
    }

    /// The raw outputs (as [`Predictor::predict_raw`], the same numbers bit for bit) and their
    /// exact derivatives with respect to the inputs: `jacobian[o · input_len + k] = ∂yₒ/∂xₖ`
    /// (row-major, [`Predictor::output_len`] × [`Predictor::input_len`]), in the inputs' units
    /// (per Pa for pressures).
    ///
    /// Forward-mode differentiation of the layers: the derivative rows are carried through each
    /// affine map and scaled by the activation's slope (ReLU's taken as 0 at 0). Costs about
    /// `1 + input_len` forward passes and allocates nothing. Errors as `predict_raw`, and when
    /// `jacobian` has the wrong length.
    pub fn predict_raw_with_jacobian(
        &mut self,
        inputs: &[f64],
        jacobian: &mut [f64],
    ) -> Result<&[f64], LearnError> {
        self.check_inputs(inputs)?;
        let (n_in, n_out) = (self.input_len(), self.output_len());
        if jacobian.len() != n_in * n_out {
            return Err(LearnError::BufferLength {
                what: "Jacobian",
                expected: n_in * n_out,
                got: jacobian.len(),
            });
        }
        self.standardise(inputs);
        let t0 = &mut self.tangents[0];
        t0.iter_mut().for_each(|t| *t = 0.0);
        for k in 0..n_in {
            t0[k * n_in + k] = 1.0 / self.input_std[k];
        }
        let last = self.layers.len() - 1;
        for (i, dense) in self.layers.iter().enumerate() {
            let (done, rest) = self.buffers.split_at_mut(i + 1);
            let (h, out) = (done[i].as_slice(), rest[0].as_mut_slice());
            run_layer(self.avx2, dense, h, out, None, true);
            let (t_done, t_rest) = self.tangents.split_at_mut(i + 1);
            let (width_in, width) = (h.len(), out.len());
            for k in 0..n_in {
                let t_in = &t_done[i][k * width_in..(k + 1) * width_in];
                let t_out = &mut t_rest[0][k * width..(k + 1) * width];
                run_layer(self.avx2, dense, t_in, t_out, None, false);
            }
            if i < last {
                let slope = &mut self.slopes[..width];
                self.activation.apply_slice_with_slope(out, slope);
                for row in t_rest[0].chunks_exact_mut(width) {
                    row.iter_mut().zip(slope.iter()).for_each(|(t, s)| *t *= s);
                }
            }
        }
        self.destandardise();
        let t = &self.tangents[self.layers.len()];
        for o in 0..n_out {
            for k in 0..n_in {
                jacobian[o * n_in + k] = t[k * n_out + o] * self.output_std[o];
            }
        }
        Ok(&self.output)
    }

    /// The decoded configuration parameters for `inputs` (see [`Predictor::predict_raw`]).
    /// Allocates nothing on success.
    pub fn predict_params(&mut self, inputs: &[f64]) -> Result<Params, LearnError> {
        let model = self.model.ok_or(LearnError::NoRepresentation)?;
        let y = self.predict_raw(inputs)?;
        decode(model, y)
    }

    /// The configuration predicted for `inputs` — pressures `[Pa]` (or the actuation inputs),
    /// then gravity `[m/s²]` if the model takes it (see [`crate::InputSpec`]). Errors for a
    /// wrong input length, non-finite inputs or a plain-regression model. Allocates nothing on
    /// success.
    pub fn predict(&mut self, inputs: &[f64]) -> Result<Configuration, LearnError> {
        let model = self.model.ok_or(LearnError::NoRepresentation)?;
        let params = self.predict_params(inputs)?;
        params.configuration().ok_or_else(|| LearnError::Decode {
            model,
            reason: format!("{params:?} is not a valid configuration"),
        })
    }

    /// The forward function as a closure borrowing the predictor: `inputs ↦ configuration`.
    pub fn as_fn(&mut self) -> impl FnMut(&[f64]) -> Result<Configuration, LearnError> + '_ {
        move |inputs| self.predict(inputs)
    }

    /// The forward function as an owning closure (`'static`, `Send`), for a control loop's
    /// thread.
    pub fn into_fn(mut self) -> impl FnMut(&[f64]) -> Result<Configuration, LearnError> + Send {
        move |inputs| self.predict(inputs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A layer of odd size (37 outputs: blocks of 16, 16, 4 and one single output) with
    /// pseudo-random weights, and an input.
    fn odd_layer() -> (Dense, Vec<f64>) {
        let (inputs, outputs) = (7, 37);
        let mut state = 7u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let dense = Dense {
            outputs,
            weights: (0..inputs * outputs).map(|_| next()).collect(),
            bias: (0..outputs).map(|_| next()).collect(),
        };
        let h = (0..inputs).map(|_| 3.0 * next()).collect();
        (dense, h)
    }

    #[test]
    fn blocked_layer_is_the_plain_sum_in_input_order_bit_for_bit() {
        let (dense, h) = odd_layer();
        // The reference: out[j] = b[j] + h[0]·w[0][j] + h[1]·w[1][j] + … summed left to right.
        let expected: Vec<f64> = (0..dense.outputs)
            .map(|j| {
                let mut acc = dense.bias[j];
                for (k, hk) in h.iter().enumerate() {
                    acc += hk * dense.weights[k * dense.outputs + j];
                }
                Activation::Tanh.apply(acc)
            })
            .collect();
        let mut out = vec![0.0; dense.outputs];
        layer(&dense, &h, &mut out, Some(Activation::Tanh), true);
        assert_eq!(out, expected);
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            let mut simd = vec![0.0; dense.outputs];
            // SAFETY: AVX2 support checked just above.
            unsafe { layer_avx2(&dense, &h, &mut simd, Some(Activation::Tanh), true) };
            assert_eq!(simd, expected);
        }
    }

    /// A model of each activation, trained briefly on a smooth 3 → 4 map (the Jacobian is
    /// exact for whatever weights it has).
    fn small_model(activation: Activation) -> crate::TrainedModel {
        let x: Vec<Vec<f64>> = (0..60)
            .map(|i| {
                let t = i as f64;
                vec![(0.37 * t).sin() * 1e4, (0.11 * t).cos() * 2e4, t * 0.01]
            })
            .collect();
        let y: Vec<Vec<f64>> = x
            .iter()
            .map(|x| vec![x[0] * 1e-4, (x[1] * 1e-4).sin(), x[2] * x[0] * 1e-4, 3.0])
            .collect();
        let set = crate::TrainingSet::new(&x, &y).unwrap();
        let params = crate::TrainParams {
            hidden: vec![19, 11],
            activation,
            epochs: 20,
            batch_size: 8,
            ..crate::TrainParams::default()
        };
        crate::fit(&set, &params).unwrap()
    }

    #[test]
    fn jacobian_is_the_derivative_of_the_forward_function() {
        for activation in Activation::ALL {
            let mut p = small_model(activation).predictor();
            let x = [3.1e3, -7.2e3, 0.21];
            let plain = p.predict_raw(&x).unwrap().to_vec();
            let mut jac = vec![0.0; 12];
            let with = p.predict_raw_with_jacobian(&x, &mut jac).unwrap().to_vec();
            assert_eq!(
                plain, with,
                "{activation}: the outputs are the same numbers"
            );
            for k in 0..3 {
                // Central differences at h and h/2, step relative to the input's spread,
                // extrapolated (Richardson): O(h⁴) error. (A plain central difference errs by
                // h²/6 of the third derivative, which a network trained to convergence has large
                // enough to miss 1e-6 at these steps.)
                let h = [1.0, 2.0, 1e-4][k];
                let mut central = |h: f64| {
                    let (mut up, mut down) = (x, x);
                    up[k] += h;
                    down[k] -= h;
                    let a = p.predict_raw(&up).unwrap().to_vec();
                    let b = p.predict_raw(&down).unwrap().to_vec();
                    (0..4)
                        .map(|o| (a[o] - b[o]) / (2.0 * h))
                        .collect::<Vec<f64>>()
                };
                let (coarse, fine) = (central(h), central(h / 2.0));
                for o in 0..4 {
                    let fd = (4.0 * fine[o] - coarse[o]) / 3.0;
                    let exact = jac[o * 3 + k];
                    let scale = (exact.abs() * h).max(1e-9) / h;
                    assert!(
                        (fd - exact).abs() < 1e-6 * scale + 1e-12 / h,
                        "{activation} ∂y{o}/∂x{k}: exact {exact:e}, differences {fd:e}"
                    );
                }
            }
            assert!(matches!(
                p.predict_raw_with_jacobian(&x, &mut [0.0; 5]),
                Err(LearnError::BufferLength {
                    expected: 12,
                    got: 5,
                    ..
                })
            ));
        }
    }
}
