//! The rod's hyperelastic section law: fibre stresses of the material's own law, integrated over
//! the cross-section.
//!
//! # Fibres
//!
//! Plane sections, each fibre in uniaxial stress: a fibre at (x, y) of the section has the axial
//! strain e = ε + u₁·y − u₂·x (ε = v₃ − 1, u the curvature, see [`crate::rod`]) and, for an
//! incompressible Yeoh or neo-Hookean material, the nominal (first Piola) stress
//!
//! ```text
//! P(λ) = 2(λ − λ⁻²)·(C10 + 2·C20·(I₁ − 3) + 3·C30·(I₁ − 3)²),   λ = 1 + e,  I₁ = λ² + 2/λ,
//! ```
//!
//! the uniaxial stress of the same strain energy the FEA engine uses. Its small-strain slope is
//! 6·C10; the rod scales it to the material's small-strain Young's modulus E
//! ([`crate::Material::youngs_modulus`]), σ(e) = E·g(e) with g(e) = P(1 + e)/(6·C10), so it
//! reduces to the linear law σ = E·e at small strain. A neo-Hookean fibre is stiffer in compression
//! and softer in tension than the linear law: at e = +0.3 the tangent is 0.68·E, at −0.25 it is
//! 1.9·E.
//!
//! # Integrated over the section
//!
//! g is replaced by the quintic g(e) ≈ e + b₂e² + b₃e³ + b₄e⁴ + b₅e⁵ fitted by least squares
//! over [`FIBRE_STRAIN_RANGE`] (the rod's documented range of validity; for Ecoflex 00-50 the
//! fit is within 0.3 % of the peak stress there, see the tests). The section's axial force and
//! moments
//!
//! ```text
//! N = ∫σ(e) dA,   M₁ = ∫σ(e)·y dA,   M₂ = −∫σ(e)·x dA
//! ```
//!
//! are then polynomials of (ε, u₁, u₂) whose coefficients are the section's area moments
//! ∫xᵃyᵇ dA up to degree 6, computed exactly for the disc minus its chambers (circular bores by
//! the binomial shift of the disc's moments, annular sectors by exact trigonometric integrals).
//! So the law is integrated over the true section without a quadrature, and its tangent
//! stiffness is exact too. The rod's equations carry forces, so each evaluation inverts the law:
//! Newton's method from a first-order prediction off the previous point's solution (or from the
//! linear law's strains), to a last step below 1e-6 in strain, after which the error is of the
//! order of its square (quadratic convergence), 1e-12. A linear-elastic material keeps the linear law
//! and costs nothing extra.
//!
//! Shear and torsion stay linear (G·A·k, G·J): their strains are small in a bending actuator.

#![allow(clippy::needless_range_loop)] // index loops read like the formulas

use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};

use crate::design::{ChamberShape, Design, Material, MaterialModel, SectionKind};

/// The fibre strains `[min, max]` over which the rod's section law holds: the quintic fit of the
/// hyperelastic fibre stress is made over this range, and strains beyond it are outside the
/// rod model's documented validity (the quintic departs from the material's law there).
/// [`crate::Simulator::simulate`] refuses solutions beyond it
/// ([`crate::SimError::BeyondStrainRange`]).
pub const FIBRE_STRAIN_RANGE: [f64; 2] = [-0.30, 0.50];

/// Uniaxial nominal stress of an incompressible fibre of the material at stretch `stretch` λ
/// `[Pa]`: P = 2(λ − λ⁻²)·∂W/∂I₁ for Yeoh and neo-Hookean laws, E·(λ − 1) for a linear-elastic
/// one.
pub fn uniaxial_stress(material: &Material, stretch: f64) -> f64 {
    let l = stretch;
    let x = l * l + 2.0 / l - 3.0;
    match material.model {
        MaterialModel::Yeoh { c10, c20, c30 } => {
            2.0 * (l - 1.0 / (l * l)) * (c10 + 2.0 * c20 * x + 3.0 * c30 * x * x)
        }
        MaterialModel::NeoHookean { c10 } => 2.0 * (l - 1.0 / (l * l)) * c10,
        MaterialModel::LinearElastic { youngs_modulus } => youngs_modulus * (l - 1.0),
    }
}

/// The rod's fibre law σ(e) = E·(e + b₂e² + b₃e³ + b₄e⁴ + b₅e⁵), E the small-strain Young's
/// modulus.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FibreLaw {
    /// E `[Pa]`.
    pub youngs_modulus: f64,
    /// (b₂, b₃, b₄, b₅); zero for a linear-elastic material.
    pub b: [f64; 4],
}

impl FibreLaw {
    /// The law of a material: for Yeoh and neo-Hookean, the quintic least-squares fit of
    /// g(e) = P(1 + e)/(6·C10) over [`FIBRE_STRAIN_RANGE`] (241 equally spaced strains) with
    /// g(0) = 0 and g′(0) = 1 kept exact. A quintic with b₅ > 0 can rise for every strain: for
    /// the elastomers here its slope stays above 0.5·E on [−0.99, 5] (tested), so a section
    /// under any load has one equilibrium strain and Newton's method finds it. A material whose
    /// fit would lose its slope there (none of the designs') keeps the linear law;
    /// [`FibreLaw::is_linear`] tells.
    pub fn of(material: &Material) -> FibreLaw {
        let e_mod = material.youngs_modulus();
        let linear = FibreLaw {
            youngs_modulus: e_mod,
            b: [0.0; 4],
        };
        let c10 = match material.model {
            MaterialModel::Yeoh { c10, .. } | MaterialModel::NeoHookean { c10 } => c10,
            MaterialModel::LinearElastic { .. } => return linear,
        };
        let [lo, hi] = FIBRE_STRAIN_RANGE;
        let (mut ata, mut atb) = (Matrix4::<f64>::zeros(), Vector4::<f64>::zeros());
        for i in 0..241 {
            let e = lo + (hi - lo) * i as f64 / 240.0;
            let e2 = e * e;
            let phi = Vector4::new(e2, e2 * e, e2 * e2, e2 * e2 * e);
            let r = uniaxial_stress(material, 1.0 + e) / (6.0 * c10) - e;
            ata += phi * phi.transpose();
            atb += phi * r;
        }
        // Normal equations: 4 unknowns, 241 points; the fit's residual is tested against the
        // material's law.
        let Some(b) = ata.cholesky().map(|c| c.solve(&atb)) else {
            return linear;
        };
        let law = FibreLaw {
            youngs_modulus: e_mod,
            b: [b[0], b[1], b[2], b[3]],
        };
        let rising = (0..=600).all(|i| {
            let e = -0.99 + 5.99 * i as f64 / 600.0;
            law.tangent(e) > 0.05 * e_mod
        });
        if rising {
            law
        } else {
            linear
        }
    }

    /// Whether the law is linear (σ = E·e).
    pub fn is_linear(&self) -> bool {
        self.b == [0.0; 4]
    }

    /// σ(e) `[Pa]`.
    pub fn stress(&self, e: f64) -> f64 {
        let [b2, b3, b4, b5] = self.b;
        self.youngs_modulus * e * (1.0 + e * (b2 + e * (b3 + e * (b4 + e * b5))))
    }

    /// dσ/de `[Pa]`.
    pub fn tangent(&self, e: f64) -> f64 {
        let [b2, b3, b4, b5] = self.b;
        self.youngs_modulus
            * (1.0 + e * (2.0 * b2 + e * (3.0 * b3 + e * (4.0 * b4 + e * 5.0 * b5))))
    }
}

/// Highest degree of the area moments the section law needs (a fibre law of degree 5 times
/// one lever arm).
const MOMENT_DEGREE: usize = 6;

/// Area moments of a cross-section, `m[a][b]` = ∫ yᵃ·xᵇ dA `[m^(a+b+2)]` for a + b ≤ 6 (zero
/// beyond), about the actuator's axis in the section's material frame.
pub type AreaMoments = [[f64; MOMENT_DEGREE + 1]; MOMENT_DEGREE + 1];

/// The area moments ∫ yᵃ·xᵇ dA (a + b ≤ 6) of the material of a section kind at arc length `s`:
/// the disc of the local outer radius, minus the chambers in the chambered part.
pub fn area_moments(design: &Design, kind: SectionKind, s: f64) -> AreaMoments {
    let mut m = disc_moments(design.outer_radius_at(s), 0.0, 0.0);
    if kind == SectionKind::Chambered {
        for c in &design.chambers {
            let hole = match c.shape {
                ChamberShape::Circular { .. } => {
                    let [cx, cy] = c.centroid();
                    disc_moments(c.bore_radius(), cx, cy)
                }
                ChamberShape::Sector => sector_moments(
                    c.inner_radius,
                    c.outer_radius,
                    c.angle - 0.5 * c.span,
                    c.angle + 0.5 * c.span,
                ),
            };
            for a in 0..=MOMENT_DEGREE {
                for b in 0..=MOMENT_DEGREE - a {
                    m[a][b] -= hole[a][b];
                }
            }
        }
    }
    m
}

fn binomial(n: usize, k: usize) -> f64 {
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

/// ∫ yᵃxᵇ dA over the disc of radius `r` centred at (cx, cy).
fn disc_moments(r: f64, cx: f64, cy: f64) -> AreaMoments {
    // About its own centre: r^(a+b+2)/(a+b+2)·∫₀^2π sinᵃ cosᵇ, zero unless a and b are even,
    // 2π·(a−1)!!(b−1)!!/(a+b)!! otherwise.
    let double_fact = |n: i64| (1..=n).rev().step_by(2).fold(1.0, |acc, k| acc * k as f64);
    let mut own = [[0.0; MOMENT_DEGREE + 1]; MOMENT_DEGREE + 1];
    for a in (0..=MOMENT_DEGREE).step_by(2) {
        for b in (0..=MOMENT_DEGREE - a).step_by(2) {
            let angular =
                2.0 * std::f64::consts::PI * double_fact(a as i64 - 1) * double_fact(b as i64 - 1)
                    / double_fact((a + b) as i64);
            own[a][b] = r.powi((a + b + 2) as i32) / (a + b + 2) as f64 * angular;
        }
    }
    // (cy + η)ᵃ (cx + ξ)ᵇ expanded.
    let mut m = [[0.0; MOMENT_DEGREE + 1]; MOMENT_DEGREE + 1];
    for a in 0..=MOMENT_DEGREE {
        for b in 0..=MOMENT_DEGREE - a {
            let mut v = 0.0;
            for i in 0..=a {
                for j in 0..=b {
                    v += binomial(a, i)
                        * binomial(b, j)
                        * cy.powi((a - i) as i32)
                        * cx.powi((b - j) as i32)
                        * own[i][j];
                }
            }
            m[a][b] = v;
        }
    }
    m
}

/// ∫ yᵃxᵇ dA over the annular sector ri ≤ ρ ≤ ro, t0 ≤ θ ≤ t1.
fn sector_moments(ri: f64, ro: f64, t0: f64, t1: f64) -> AreaMoments {
    let mut m = [[0.0; MOMENT_DEGREE + 1]; MOMENT_DEGREE + 1];
    for a in 0..=MOMENT_DEGREE {
        for b in 0..=MOMENT_DEGREE - a {
            let n = (a + b + 2) as i32;
            let radial = (ro.powi(n) - ri.powi(n)) / n as f64;
            m[a][b] = radial * trig_integral(b, a, t0, t1);
        }
    }
    m
}

/// ∫_{t0}^{t1} cosᵇθ·sinᵃθ dθ, exactly: cosᵇ sinᵃ = 2⁻ᵇ(2i)⁻ᵃ Σ C(b,j)C(a,k)(−1)^(a−k)
/// e^{i(2j−b+2k−a)θ}, each exponential integrated in closed form.
fn trig_integral(b: usize, a: usize, t0: f64, t1: f64) -> f64 {
    let (mut re, mut im) = (0.0, 0.0);
    for j in 0..=b {
        for k in 0..=a {
            let c = binomial(b, j)
                * binomial(a, k)
                * if (a - k).is_multiple_of(2) { 1.0 } else { -1.0 };
            let freq = (2 * j + 2 * k) as i64 - (a + b) as i64;
            if freq == 0 {
                re += c * (t1 - t0);
            } else {
                let w = freq as f64;
                // ∫ e^{iwθ} = (e^{iwt1} − e^{iwt0})/(iw) = (sin wt1 − sin wt0)/w
                //                                        − i(cos wt1 − cos wt0)/w
                re += c * ((w * t1).sin() - (w * t0).sin()) / w;
                im -= c * ((w * t1).cos() - (w * t0).cos()) / w;
            }
        }
    }
    // Divide by 2^b (2i)^a: i^a cycles 1, i, −1, −i.
    let scale = 2f64.powi((a + b) as i32);
    let (re, im) = (re / scale, im / scale);
    match a % 4 {
        0 => re,
        1 => im,  // (re + i·im)/i = im − i·re
        2 => -re, // /(−1)
        _ => -im, // /(−i) = i·(…): real part −im
    }
}

/// Monomials z₀^m₀ z₁^m₁ z₂^m₂ of degree 0 to 5, by degree (1, then 3, 6, 10, 15, 21 of them).
const MONOMIALS: [[usize; 3]; N_MONO] = monomials();
const N_MONO: usize = 56;

const fn monomials() -> [[usize; 3]; N_MONO] {
    let mut out = [[0; 3]; N_MONO];
    let mut n = 0;
    let mut d = 0;
    while d <= 5 {
        let mut m0 = d as i64;
        while m0 >= 0 {
            let mut m1 = (d as i64) - m0;
            while m1 >= 0 {
                out[n] = [m0 as usize, m1 as usize, d - m0 as usize - m1 as usize];
                n += 1;
                m1 -= 1;
            }
            m0 -= 1;
        }
        d += 1;
    }
    out
}

/// The monomials of [`MONOMIALS`] at z, one product each (generated from the table's order:
/// every monomial is z₀, z₁ or z₂ times one of lower degree; checked by a test).
#[inline(always)]
fn monomial_values(z: &Vector3<f64>) -> [f64; N_MONO] {
    let (a, b, c) = (z[0], z[1], z[2]);
    let m1 = a;
    let m2 = b;
    let m3 = c;
    let m4 = a * m1;
    let m5 = a * m2;
    let m6 = a * m3;
    let m7 = b * m2;
    let m8 = b * m3;
    let m9 = c * m3;
    let m10 = a * m4;
    let m11 = a * m5;
    let m12 = a * m6;
    let m13 = a * m7;
    let m14 = a * m8;
    let m15 = a * m9;
    let m16 = b * m7;
    let m17 = b * m8;
    let m18 = b * m9;
    let m19 = c * m9;
    let m20 = a * m10;
    let m21 = a * m11;
    let m22 = a * m12;
    let m23 = a * m13;
    let m24 = a * m14;
    let m25 = a * m15;
    let m26 = a * m16;
    let m27 = a * m17;
    let m28 = a * m18;
    let m29 = a * m19;
    let m30 = b * m16;
    let m31 = b * m17;
    let m32 = b * m18;
    let m33 = b * m19;
    let m34 = c * m19;
    let m35 = a * m20;
    let m36 = a * m21;
    let m37 = a * m22;
    let m38 = a * m23;
    let m39 = a * m24;
    let m40 = a * m25;
    let m41 = a * m26;
    let m42 = a * m27;
    let m43 = a * m28;
    let m44 = a * m29;
    let m45 = a * m30;
    let m46 = a * m31;
    let m47 = a * m32;
    let m48 = a * m33;
    let m49 = a * m34;
    let m50 = b * m30;
    let m51 = b * m31;
    let m52 = b * m32;
    let m53 = b * m33;
    let m54 = b * m34;
    let m55 = c * m34;
    [
        1.0, m1, m2, m3, m4, m5, m6, m7, m8, m9, m10, m11, m12, m13, m14, m15, m16, m17, m18, m19,
        m20, m21, m22, m23, m24, m25, m26, m27, m28, m29, m30, m31, m32, m33, m34, m35, m36, m37,
        m38, m39, m40, m41, m42, m43, m44, m45, m46, m47, m48, m49, m50, m51, m52, m53, m54, m55,
    ]
}

/// Monomials of degree ≤ 4 (the tangent's), the first 35 of [`MONOMIALS`].
const TANGENT_MONOMIALS: usize = 35;

/// Upper-triangle entries (row, column) of the symmetric tangent.
const UPPER: [(usize, usize); 6] = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)];

/// A solution of a section law at one point: Newton's start for a nearby point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Near {
    /// (ε, u₁, u₂).
    pub strain: Vector3<f64>,
    /// (N, M₁, M₂).
    pub force: Vector3<f64>,
    /// The inverse tangent there.
    pub compliance: Matrix3<f64>,
}

/// The section law of one cross-section in the rod's variables: (N, M₁, M₂) as polynomials of
/// z = (ε, u₁, u₂), and its tangent, with a calibration's stiffness factors folded in.
#[derive(Debug, Clone, PartialEq)]
#[repr(C, align(16))]
pub(crate) struct SectionLaw {
    /// Per monomial of degree ≤ 4 of [`MONOMIALS`]: its coefficients in the three forces, a
    /// zero, then in the six tangent entries of [`UPPER`] (monomial-major, so that the sums run
    /// side by side, in rows of 16-byte aligned pairs).
    low: [[f64; 10]; TANGENT_MONOMIALS],
    /// Per monomial of degree 5: its coefficients in the three forces, and a zero.
    high: [[f64; 4]; N_MONO - TANGENT_MONOMIALS],
    linear: bool,
}

fn multinomial(m: &[usize; 3]) -> f64 {
    let f = |n: usize| (1..=n).fold(1.0, |acc, k| acc * k as f64);
    f(m[0] + m[1] + m[2]) / (f(m[0]) * f(m[1]) * f(m[2]))
}

impl SectionLaw {
    /// The law of a section with area moments `mu` and fibre law `law`, its strains scaled by
    /// `scale` = (√axial, √bending, √bending) (all 1 without a calibration): the forces are
    /// D·F(D·z) with D = diag(scale), the linear part D·K·D.
    pub(crate) fn new(mu: &AreaMoments, law: &FibreLaw, scale: [f64; 3]) -> SectionLaw {
        // Fibre strain e = ε + u₁·y − u₂·x = z′·ψ with ψ = (1, y, x) and z′ = P·D·z,
        // P = diag(1, 1, −1); the forces are P·D·(∫σ(z′·ψ)·ψ dA).
        let pd = [scale[0], scale[1], -scale[2]];
        // ∫ ψ_α·ψ_β·y^p·x^q dA with ψ = (1, y, x) as exponent shifts.
        let shift = |alpha: usize| match alpha {
            0 => (0, 0),
            1 => (1, 0),
            _ => (0, 1),
        };
        let coef = [1.0, law.b[0], law.b[1], law.b[2], law.b[3]];
        let e = law.youngs_modulus;
        let mut force = [[0.0; 3]; N_MONO];
        let mut tangent = [[0.0; 6]; TANGENT_MONOMIALS];
        for (idx, m) in MONOMIALS.iter().enumerate() {
            let k = m[0] + m[1] + m[2];
            let zscale =
                pd[0].powi(m[0] as i32) * pd[1].powi(m[1] as i32) * pd[2].powi(m[2] as i32);
            if k >= 1 {
                for (alpha, v) in force[idx].iter_mut().enumerate() {
                    let (sa, sb) = shift(alpha);
                    *v = pd[alpha]
                        * zscale
                        * e
                        * coef[k - 1]
                        * multinomial(m)
                        * mu[m[1] + sa][m[2] + sb];
                }
            }
            if k < 5 {
                for (t, &(alpha, beta)) in tangent[idx].iter_mut().zip(&UPPER) {
                    let (sa, sb) = shift(alpha);
                    let (ta, tb) = shift(beta);
                    *t = pd[alpha]
                        * pd[beta]
                        * zscale
                        * e
                        * (k + 1) as f64
                        * coef[k]
                        * multinomial(m)
                        * mu[m[1] + sa + ta][m[2] + sb + tb];
                }
            }
        }
        let mut low = [[0.0; 10]; TANGENT_MONOMIALS];
        for (j, row) in low.iter_mut().enumerate() {
            row[..3].copy_from_slice(&force[j]);
            row[4..].copy_from_slice(&tangent[j]);
        }
        let mut high = [[0.0; 4]; N_MONO - TANGENT_MONOMIALS];
        for (j, row) in high.iter_mut().enumerate() {
            row[..3].copy_from_slice(&force[TANGENT_MONOMIALS + j]);
        }
        SectionLaw {
            linear: law.is_linear(),
            low,
            high,
        }
    }

    /// (N, M₁, M₂) and the tangent ∂(N, M₁, M₂)/∂(ε, u₁, u₂) at z.
    #[inline(always)]
    pub(crate) fn eval(&self, z: &Vector3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
        let mono = monomial_values(z);
        let mut acc = [0.0; 10];
        for (row, m) in self.low.iter().zip(&mono[..TANGENT_MONOMIALS]) {
            for k in 0..10 {
                acc[k] += row[k] * m;
            }
        }
        for (row, m) in self.high.iter().zip(&mono[TANGENT_MONOMIALS..]) {
            for k in 0..4 {
                acc[k] += row[k] * m;
            }
        }
        let f = Vector3::new(acc[0], acc[1], acc[2]);
        let mut t = Matrix3::zeros();
        for (&v, &(i, j)) in acc[4..].iter().zip(&UPPER) {
            t[(i, j)] = v;
            t[(j, i)] = v;
        }
        (f, t)
    }

    /// The strains z = (ε, u₁, u₂) that carry the section forces `w` = (N, M₁, M₂), and the
    /// compliance (the inverse tangent) there. `linear` is the small-strain compliance,
    /// `radius` the section's outer radius (curvatures count as strains u·radius in the
    /// convergence test), `near` the solution at a nearby point (strains, forces, compliance:
    /// Newton's method starts from its first-order prediction z + C·(w − f); else from the
    /// linear law's strains). NaN strains when Newton's method fails from both (strains far
    /// outside [`FIBRE_STRAIN_RANGE`]).
    #[inline(always)]
    pub(crate) fn strains(
        &self,
        w: &Vector3<f64>,
        linear: &Matrix3<f64>,
        radius: f64,
        near: Option<&Near>,
    ) -> (Vector3<f64>, Matrix3<f64>) {
        if self.linear {
            return (linear * w, *linear);
        }
        if let Some(n) = near {
            if let Some(found) = self.newton(w, n.strain + n.compliance * (w - n.force), radius) {
                return found;
            }
        }
        self.newton(w, linear * w, radius)
            .unwrap_or((Vector3::repeat(f64::NAN), *linear))
    }

    /// Newton's method for f(z) = w from z, to a last step below 1e-6 in strain (the error
    /// after it is of the order of its square: quadratic convergence).
    #[inline(always)]
    fn newton(
        &self,
        w: &Vector3<f64>,
        mut z: Vector3<f64>,
        radius: f64,
    ) -> Option<(Vector3<f64>, Matrix3<f64>)> {
        for _ in 0..40 {
            let (f, t) = self.eval(&z);
            let compliance = t.try_inverse()?;
            let d = compliance * (w - f);
            z += d;
            let size = d[0].abs() + radius * (d[1].abs() + d[2].abs());
            if size <= 1e-6 {
                return Some((z, compliance));
            }
            if !size.is_finite() {
                return None;
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monomials_are_all_of_degree_up_to_five_once() {
        let mut seen = std::collections::HashSet::new();
        for (i, m) in MONOMIALS.iter().enumerate() {
            let d = m[0] + m[1] + m[2];
            assert!(d <= 5);
            // Sorted by degree: the first 35 are those of degree ≤ 4.
            assert_eq!(d <= 4, i < TANGENT_MONOMIALS, "{m:?} at {i}");
            assert!(seen.insert(*m));
        }
    }

    /// The bores' section of the soft design, chamber 0 turned off the axes.
    fn bore_law(scale: [f64; 3]) -> (SectionLaw, f64) {
        let mut d =
            Design::from_toml_str(include_str!("../../../designs/soft-bores.toml")).unwrap();
        d.chambers[0].angle += 0.3;
        let s = 0.5 * d.length;
        let mu = area_moments(&d, SectionKind::Chambered, s);
        (
            SectionLaw::new(&mu, &FibreLaw::of(&d.body), scale),
            d.outer_radius_at(s),
        )
    }

    #[test]
    fn the_tangent_is_the_derivative_of_the_forces() {
        for scale in [[1.0; 3], [1.2, 0.8, 0.8]] {
            let (law, r) = bore_law(scale);
            let z = Vector3::new(0.05, 12.0 / r * 0.01, -8.0 / r * 0.01);
            let (_, t) = law.eval(&z);
            for j in 0..3 {
                let h = 1e-6 * if j == 0 { 1.0 } else { 1.0 / r };
                let (mut zp, mut zm) = (z, z);
                zp[j] += h;
                zm[j] -= h;
                let d = (law.eval(&zp).0 - law.eval(&zm).0) / (2.0 * h);
                for i in 0..3 {
                    let size = t.column(j).amax();
                    assert!(
                        (d[i] - t[(i, j)]).abs() < 1e-6 * size,
                        "scale {scale:?} entry ({i}, {j}): {} vs {}",
                        t[(i, j)],
                        d[i]
                    );
                }
            }
        }
    }

    #[test]
    fn strains_invert_the_forces() {
        let (law, r) = bore_law([1.0; 3]);
        let (_, t0) = law.eval(&Vector3::zeros());
        let linear = t0.try_inverse().unwrap();
        for z in [
            Vector3::new(0.02, 0.0, 0.0),
            Vector3::new(0.1, 0.2 / r, -0.15 / r),
            Vector3::new(-0.05, -0.25 / r, 0.1 / r),
        ] {
            let (w, _) = law.eval(&z);
            let (got, c) = law.strains(&w, &linear, r, None);
            let err = (got[0] - z[0]).abs() + r * ((got[1] - z[1]).abs() + (got[2] - z[2]).abs());
            assert!(err < 1e-12, "{z:?}: got {got:?}");
            let (_, t) = law.eval(&got);
            assert!((c * t - Matrix3::identity()).amax() < 1e-5);
        }
    }

    #[test]
    fn monomials_are_evaluated_in_table_order() {
        // The forces of a law whose force coefficients are 1 for one monomial at a time pick
        // out that monomial's value.
        let (mut law, _) = bore_law([1.0; 3]);
        let z = Vector3::<f64>::new(0.3, -0.7, 1.3);
        for (i, m) in MONOMIALS.iter().enumerate() {
            law.low = [[0.0; 10]; TANGENT_MONOMIALS];
            law.high = [[0.0; 4]; N_MONO - TANGENT_MONOMIALS];
            if i < TANGENT_MONOMIALS {
                law.low[i][0] = 1.0;
            } else {
                law.high[i - TANGENT_MONOMIALS][0] = 1.0;
            }
            let want = z[0].powi(m[0] as i32) * z[1].powi(m[1] as i32) * z[2].powi(m[2] as i32);
            let got = law.eval(&z).0[0];
            assert!(
                (got - want).abs() < 1e-14 * want.abs().max(1.0),
                "{m:?}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn trig_integrals_match_a_fine_quadrature() {
        for (b, a) in [
            (0, 0),
            (1, 0),
            (0, 1),
            (2, 3),
            (5, 0),
            (0, 5),
            (3, 2),
            (1, 4),
        ] {
            for (t0, t1) in [(0.3, 1.7), (-2.0, 0.4), (0.0, std::f64::consts::TAU)] {
                let n = 20_000;
                let h = (t1 - t0) / n as f64;
                // Composite Simpson.
                let f = |t: f64| t.cos().powi(b as i32) * t.sin().powi(a as i32);
                let mut s = f(t0) + f(t1);
                for i in 1..n {
                    s += f(t0 + h * i as f64) * if i % 2 == 1 { 4.0 } else { 2.0 };
                }
                let q = s * h / 3.0;
                let exact = trig_integral(b, a, t0, t1);
                assert!(
                    (q - exact).abs() < 1e-12,
                    "cos^{b} sin^{a} on [{t0}, {t1}]: {exact} vs {q}"
                );
            }
        }
    }
}
