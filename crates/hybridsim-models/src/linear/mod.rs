//! The linear supervisor of the paper's appendix (`book/src/model.md` section 9): a
//! finite family of linear plants `x' = A_p x + B_p u`, `y = C_p x`, one
//! observer per candidate, candidate controls `u = F_p x_p`, output errors
//! `e_p = C_p x_p − y`, performance `π_p' = |e_p|²`, and the additive
//! hysteresis `min_p π_p + h ≤ π_σ`. Matrices are nalgebra's; the flow runs
//! on slices without allocation.

pub mod scenario;

use hybridsim::model::{Cause, Guard, HybridModel, ModelError, Transition};
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// One candidate with its matrices, observer gain `K` and control gain `F`.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// Its name.
    pub name: Arc<str>,
    /// `A_p` (n×n).
    pub a: DMatrix<f64>,
    /// `B_p` (n×m).
    pub b: DMatrix<f64>,
    /// `C_p` (k×n).
    pub c: DMatrix<f64>,
    /// `K_p` (n×k).
    pub k: DMatrix<f64>,
    /// `F_p` (m×n).
    pub f: DMatrix<f64>,
    /// `A_p + K_p C_p`, precomputed.
    pub observer: DMatrix<f64>,
}

/// The supervisor's mode: the selected candidate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinearMode {
    /// Name of σ.
    pub sigma: Arc<str>,
    /// Its index.
    pub index: usize,
}

/// The linear supervisor.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearSupervisor {
    /// The candidates.
    pub candidates: Vec<Candidate>,
    /// Index of the true plant `p*`.
    pub p_true: usize,
    /// The hysteresis constant `h > 0`.
    pub h: f64,
}

/// `out += M·x` for a column-major nalgebra matrix, on slices.
#[inline]
fn mat_vec_add(m: &DMatrix<f64>, x: &[f64], out: &mut [f64]) {
    let (rows, cols) = m.shape();
    let data = m.as_slice();
    for j in 0..cols {
        let xj = x[j];
        for i in 0..rows {
            out[i] += data[j * rows + i] * xj;
        }
    }
}

/// Most inputs and outputs of one candidate (stack buffers in the flow).
pub const MAX_IO: usize = 8;

impl LinearSupervisor {
    /// State dimension of the plant.
    pub fn n(&self) -> usize {
        self.candidates[0].a.nrows()
    }

    /// First index of observer `p`.
    pub fn obs(&self, p: usize) -> usize {
        self.n() * (1 + p)
    }

    /// Index of `π_p`.
    pub fn perf(&self, p: usize) -> usize {
        self.n() * (1 + self.candidates.len()) + p
    }

    /// `argmin_p π_p`, ties to the lowest index.
    pub fn argmin(&self, y: &[f64]) -> usize {
        (1..self.candidates.len()).fold(0, |best, p| if y[self.perf(p)] < y[self.perf(best)] { p } else { best })
    }

    /// The mode with σ = `index`.
    pub fn mode(&self, index: usize) -> LinearMode {
        LinearMode {
            sigma: self.candidates[index].name.clone(),
            index,
        }
    }

    /// The guard `π_σ − min_p π_p − h`.
    pub fn hysteresis(&self, index: usize, y: &[f64]) -> f64 {
        y[self.perf(index)] - y[self.perf(self.argmin(y))] - self.h
    }
}

impl HybridModel for LinearSupervisor {
    type Mode = LinearMode;

    fn dim(&self) -> usize {
        self.n() * (1 + self.candidates.len()) + self.candidates.len()
    }

    fn flow(&self, mode: &LinearMode, _t: f64, y: &[f64], dy: &mut [f64]) {
        let n = self.n();
        let star = &self.candidates[self.p_true];
        let sigma = &self.candidates[mode.index];
        // u = F_σ x_σ; y_out = C* x.
        let mut u = [0.0; MAX_IO];
        let m = sigma.f.nrows();
        mat_vec_add(
            &sigma.f,
            &y[self.obs(mode.index)..self.obs(mode.index) + n],
            &mut u[..m],
        );
        let mut out = [0.0; MAX_IO];
        let k = star.c.nrows();
        mat_vec_add(&star.c, &y[..n], &mut out[..k]);
        // Plant.
        dy[..n].iter_mut().for_each(|v| *v = 0.0);
        mat_vec_add(&star.a, &y[..n], &mut dy[..n]);
        mat_vec_add(&star.b, &u[..m], &mut dy[..n]);
        // Observers (A_p + K_p C_p) x_p + B_p u − K_p y, and π_p' = |e_p|².
        for (p, cand) in self.candidates.iter().enumerate() {
            let i = self.obs(p);
            let (x_p, rest) = (&y[i..i + n], &mut dy[i..i + n]);
            rest.iter_mut().for_each(|v| *v = 0.0);
            mat_vec_add(&cand.observer, x_p, rest);
            mat_vec_add(&cand.b, &u[..m], rest);
            let mut minus_out = [0.0; MAX_IO];
            for (a, b) in minus_out.iter_mut().zip(&out[..k]) {
                *a = -b;
            }
            mat_vec_add(&cand.k, &minus_out[..k], rest);
            let mut e = [0.0; MAX_IO];
            mat_vec_add(&cand.c, x_p, &mut e[..cand.c.nrows()]);
            let err2: f64 = e[..k].iter().zip(&out[..k]).map(|(a, b)| (a - b) * (a - b)).sum();
            dy[self.perf(p)] = err2;
        }
    }

    fn guards(&self, _mode: &LinearMode, guards: &mut Vec<Guard>) {
        guards.push(Guard::jump_set("hysteresis"));
    }

    fn eval_guards(&self, mode: &LinearMode, _t: f64, y: &[f64], g: &mut [f64]) {
        g[0] = self.hysteresis(mode.index, y);
    }

    fn jump(
        &self,
        _mode: &LinearMode,
        _cause: Cause<'_>,
        _t: f64,
        y: &mut [f64],
    ) -> Result<Transition<LinearMode>, ModelError> {
        Ok(Transition::to(self.mode(self.argmin(y))).labelled("switch"))
    }
}

/// A matrix as rows of numbers.
pub type Rows = Vec<Vec<f64>>;

/// A candidate as written: `K` or `observer_poles`, `F` or `controller_poles`.
#[derive(Debug, Clone, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CandidateSpec {
    /// Its name.
    pub name: String,
    /// `A_p`.
    #[serde(rename = "A")]
    pub a: Rows,
    /// `B_p`.
    #[serde(rename = "B")]
    pub b: Rows,
    /// `C_p`.
    #[serde(rename = "C")]
    pub c: Rows,
    /// `K_p`.
    #[serde(rename = "K", default)]
    pub k: Option<Rows>,
    /// Real poles for `A_p + K_p C_p` (single output), instead of `K`.
    #[serde(default)]
    pub observer_poles: Option<Vec<f64>>,
    /// `F_p`.
    #[serde(rename = "F", default)]
    pub f: Option<Rows>,
    /// Real poles for `A_p + B_p F_p` (single input), instead of `F`.
    #[serde(default)]
    pub controller_poles: Option<Vec<f64>>,
}

/// The fields of a `"model": "linear-supervisor"` scenario.
#[derive(Debug, Clone, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct LinearFields {
    /// The candidates.
    pub candidates: Vec<CandidateSpec>,
    /// Name of the true plant.
    pub p_true: String,
    /// `h > 0`.
    pub h: f64,
    /// The plant's initial state.
    pub x0: Vec<f64>,
    /// `"zero"` (default), `"plant"`, or one initial observer state per candidate.
    #[serde(default)]
    pub estimator_init: Option<serde_json::Value>,
    /// `π_p(0)` (default 0, as in the appendix).
    #[serde(default)]
    pub pi0: f64,
}

pub use hybridsim_io::registry::{FieldError, FieldErrors};

fn matrix(rows: &Rows, field: &str, shape: Option<(usize, usize)>) -> Result<DMatrix<f64>, FieldError> {
    let r = rows.len();
    let c = rows.first().map_or(0, |row| row.len());
    if r == 0 || c == 0 || rows.iter().any(|row| row.len() != c) {
        return Err(FieldError::new(
            field,
            format!("must be a non-empty matrix with rows of equal length, found {r} rows"),
        ));
    }
    if let Some((er, ec)) = shape {
        if (r, c) != (er, ec) {
            return Err(FieldError::new(field, format!("must be {er}×{ec}, found {r}×{c}")));
        }
    }
    if rows.iter().flatten().any(|v| !v.is_finite()) {
        return Err(FieldError::new(field, "must hold finite numbers"));
    }
    Ok(DMatrix::from_fn(r, c, |i, j| rows[i][j]))
}

/// `F` with `eig(A + B F)` = `poles`, for a single input (Ackermann's formula).
pub fn place(a: &DMatrix<f64>, b: &DMatrix<f64>, poles: &[f64]) -> Option<DMatrix<f64>> {
    let n = a.nrows();
    if b.ncols() != 1 || poles.len() != n {
        return None;
    }
    let mut ctrb = DMatrix::zeros(n, n);
    let mut col = b.clone();
    for j in 0..n {
        ctrb.set_column(j, &col.column(0));
        col = a * &col;
    }
    let inv = ctrb.try_inverse()?;
    let mut phi = DMatrix::identity(n, n);
    for &p in poles {
        phi = &phi * (a - DMatrix::identity(n, n) * p);
    }
    let last = inv.row(n - 1).into_owned();
    let k = last * phi;
    Some(DMatrix::from_fn(1, n, |_, j| -k[j]))
}

/// The largest real part of the eigenvalues of `m`.
pub fn spectral_abscissa(m: &DMatrix<f64>) -> f64 {
    // NaN if any eigenvalue is not finite (f64::max would drop a NaN and
    // let an overflowed matrix pass as Hurwitz).
    let mut abscissa = f64::NEG_INFINITY;
    for z in m.complex_eigenvalues().iter() {
        if !z.re.is_finite() {
            return f64::NAN;
        }
        abscissa = abscissa.max(z.re);
    }
    abscissa
}

impl LinearFields {
    /// Validates into a supervisor, its initial state and mode.
    /// Every error of the common fields and one per candidate (each
    /// candidate's first) is reported.
    pub fn validate(self) -> Result<(LinearSupervisor, Vec<f64>, LinearMode), FieldErrors> {
        let mut errors = FieldErrors::collect();
        if self.candidates.is_empty() {
            return Err(FieldError::new("candidates", "must hold at least one candidate").into());
        }
        if !(self.h.is_finite() && self.h > 0.0) {
            errors.push(FieldError::new(
                "h",
                format!("must be a finite number > 0, found {}", self.h),
            ));
        }
        if !(self.pi0.is_finite() && self.pi0 >= 0.0) {
            errors.push(FieldError::new(
                "pi0",
                format!("must be a finite number ≥ 0, found {}", self.pi0),
            ));
        }
        let n = self.x0.len();
        if n == 0 || self.x0.iter().any(|v| !v.is_finite()) {
            errors.push(FieldError::new("x0", "must be a non-empty list of finite numbers"));
            // The candidates' shapes are checked against the state size.
            return Err(errors);
        }
        let mut candidates: Vec<Candidate> = Vec::new();
        for (i, spec) in self.candidates.iter().enumerate() {
            let checked = (|| -> Result<Candidate, FieldError> {
                let at = |f: &str| format!("candidates[{i}].{f}");
                if candidates.iter().any(|c| *c.name == *spec.name) {
                    return Err(FieldError::new(
                        at("name"),
                        format!("duplicate candidate `{}`", spec.name),
                    ));
                }
                let a = matrix(&spec.a, &at("A"), Some((n, n)))?;
                let b = matrix(&spec.b, &at("B"), None)?;
                let c = matrix(&spec.c, &at("C"), None)?;
                let (m, k_out) = (b.ncols(), c.nrows());
                if b.nrows() != n || c.ncols() != n {
                    return Err(FieldError::new(
                        at("B"),
                        format!("B must have {n} rows and C {n} columns"),
                    ));
                }
                if m > MAX_IO || k_out > MAX_IO {
                    return Err(FieldError::new(
                        at("B"),
                        format!("at most {MAX_IO} inputs and outputs are supported"),
                    ));
                }
                let k = match (&spec.k, &spec.observer_poles) {
                    (Some(rows), None) => matrix(rows, &at("K"), Some((n, k_out)))?,
                    (None, Some(poles)) => place(&a.transpose(), &c.transpose(), poles)
                        .map(|f| f.transpose())
                        .ok_or_else(|| {
                            FieldError::new(
                                at("observer_poles"),
                                format!(
                                    "cannot place {} poles: needs one output, n poles and an observable (A, C)",
                                    poles.len()
                                ),
                            )
                        })?,
                    _ => return Err(FieldError::new(at("K"), "give exactly one of `K` and `observer_poles`")),
                };
                let f = match (&spec.f, &spec.controller_poles) {
                    (Some(rows), None) => matrix(rows, &at("F"), Some((m, n)))?,
                    (None, Some(poles)) => place(&a, &b, poles).ok_or_else(|| {
                        FieldError::new(
                            at("controller_poles"),
                            format!(
                                "cannot place {} poles: needs one input, n poles and a controllable (A, B)",
                                poles.len()
                            ),
                        )
                    })?,
                    _ => {
                        return Err(FieldError::new(
                            at("F"),
                            "give exactly one of `F` and `controller_poles`",
                        ))
                    }
                };
                let observer = &a + &k * &c;
                let closed = &a + &b * &f;
                // Gains that overflow make the closed loops non-finite (and a NaN
                // spectral abscissa would pass a `>= 0` test).
                for (what, field, m) in [("A + K C", "K", &observer), ("A + B F", "F", &closed)] {
                    if m.iter().any(|v| !v.is_finite()) {
                        return Err(FieldError::new(
                            at(field),
                            format!("candidate `{}`: {what} is not finite (the gains overflow)", spec.name),
                        ));
                    }
                }
                let (so, sc) = (spectral_abscissa(&observer), spectral_abscissa(&closed));
                for (what, field, abscissa) in [("A + K C", "K", so), ("A + B F", "F", sc)] {
                    if abscissa.is_nan() {
                        return Err(FieldError::new(
                            at(field),
                            format!(
                                "candidate `{}`: the eigenvalues of {what} are not finite (the gains overflow)",
                                spec.name
                            ),
                        ));
                    }
                }
                if so >= 0.0 {
                    return Err(FieldError::new(
                        at("K"),
                        format!(
                            "candidate `{}`: A + K C is not Hurwitz (largest real part of an eigenvalue {so})",
                            spec.name
                        ),
                    ));
                }
                if sc >= 0.0 {
                    return Err(FieldError::new(
                        at("F"),
                        format!(
                            "candidate `{}`: A + B F is not Hurwitz (largest real part of an eigenvalue {sc})",
                            spec.name
                        ),
                    ));
                }
                Ok(Candidate {
                    name: Arc::from(spec.name.as_str()),
                    a,
                    b,
                    c,
                    k,
                    f,
                    observer,
                })
            })();
            match checked {
                Ok(c) => candidates.push(c),
                Err(e) => errors.push(e),
            }
        }
        errors.check()?;
        let (m0, k0) = (candidates[0].b.ncols(), candidates[0].c.nrows());
        if let Some(i) = candidates.iter().position(|c| c.b.ncols() != m0 || c.c.nrows() != k0) {
            return Err(FieldError::new(
                format!("candidates[{i}].B"),
                "every candidate needs the same numbers of inputs and outputs",
            )
            .into());
        }
        let p_true = candidates
            .iter()
            .position(|c| *c.name == *self.p_true)
            .ok_or_else(|| FieldError::new("p_true".to_string(), format!("unknown candidate `{}`", self.p_true)))?;
        let model = LinearSupervisor {
            candidates,
            p_true,
            h: self.h,
        };
        let mut y = vec![0.0; model.dim()];
        y[..n].copy_from_slice(&self.x0);
        match &self.estimator_init {
            None => {}
            Some(serde_json::Value::String(s)) if s == "zero" => {}
            Some(serde_json::Value::String(s)) if s == "plant" => {
                for p in 0..model.candidates.len() {
                    let i = model.obs(p);
                    y.copy_within(0..n, i);
                }
            }
            Some(v) => {
                let states: Vec<Vec<f64>> = serde_json::from_value(v.clone()).map_err(|_| {
                    FieldError::new(
                        "estimator_init".to_string(),
                        "expected \"zero\", \"plant\" or one initial state per candidate".to_string(),
                    )
                })?;
                if states.len() != model.candidates.len()
                    || states.iter().any(|s| s.len() != n || s.iter().any(|v| !v.is_finite()))
                {
                    return Err(FieldError::new(
                        "estimator_init",
                        format!("must hold {} finite states of {n} components", model.candidates.len()),
                    )
                    .into());
                }
                for (p, s) in states.iter().enumerate() {
                    let i = model.obs(p);
                    y[i..i + n].copy_from_slice(s);
                }
            }
        }
        for p in 0..model.candidates.len() {
            let i = model.perf(p);
            y[i] = self.pi0;
        }
        let mode = model.mode(model.argmin(&y));
        Ok((model, y, mode))
    }
}
