//! TP-GMR: retrieving a trajectory for new frames (Calinon 2016, "A tutorial on
//! task-parameterized movement learning and retrieval", Sec. 3; what PbDlib's
//! `demo_TPGMR` does). For the frames of a new situation, the product of Eq. (1) gives
//! one Gaussian N(µ̂_i, Σ̂_i) per component in the base frame; Gaussian mixture
//! regression then conditions the mixture on the input variables I (time by default) to
//! give the output variables O:
//!
//! - h_i(x_I) ∝ π_i N(x_I | µ̂_i,I, Σ̂_i,II)
//! - µ_i,O|I = µ̂_i,O + Σ̂_i,OI Σ̂_i,II⁻¹ (x_I − µ̂_i,I),  Σ_i,O|I = Σ̂_i,OO − Σ̂_i,OI Σ̂_i,II⁻¹ Σ̂_i,IO
//! - µ_O|I = Σ h_i µ_i,O|I,  Σ_O|I = Σ h_i (Σ_i,O|I + µ_i,O|I µ_i,O|Iᵀ) − µ_O|I µ_O|Iᵀ
//!
//! [`Gmr::set_frames`] computes the product and everything of the conditioning that does
//! not depend on x_I (once for frames constant in a situation, every step for moving
//! ones); [`Gmr::step`] conditions on one x_I. Neither allocates: every buffer is made by
//! [`Gmr::new`].

use crate::linalg::{chol_logdet, cholesky, forward_solve, lower_inverse};
use crate::model::TpGmm;

/// What a retrieval can fail on, saying what was expected.
#[derive(Clone, Debug, PartialEq)]
pub struct GmrError(pub String);

impl std::fmt::Display for GmrError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for GmrError {}

const LOG_2PI: f64 = 1.8378770664093453;

/// The product of Eq. (1) with full covariances: one N(µ̂_i, Σ̂_i) per component in the
/// base frame, for a step's frames. What TP-GMR conditions, and the model's density in ξ
/// for those frames (the held-out score of [`crate::select_by_cv`]). Allocates nothing
/// after [`Product::new`].
pub struct Product {
    k: usize,
    d: usize,
    p: usize,
    /// Σ_i,j and µ_i,j of the model.
    sigma: Vec<f64>,
    mu: Vec<f64>,
    // µ̂_i (K×D), Σ̂_i (K×D×D)
    mu_hat: Vec<f64>,
    sigma_hat: Vec<f64>,
    // scratch
    s: Vec<f64>,
    l: Vec<f64>,
    li: Vec<f64>,
    prec: Vec<f64>,
    lam: Vec<f64>,
    eta: Vec<f64>,
    m: Vec<f64>,
    pm: Vec<f64>,
}

/// Gaussian mixture regression of a TP-GMM for the frames of one situation.
pub struct Gmr {
    k: usize,
    inputs: Vec<usize>,
    outputs: Vec<usize>,
    log_priors: Vec<f64>,
    product: Product,
    // what the conditioning needs of each component: µ̂_I, µ̂_O, the Cholesky factor of
    // Σ̂_II and its log-determinant, G = Σ̂_OI Σ̂_II⁻¹ (O×I), Σ_O|I (O×O)
    mu_in: Vec<f64>,
    mu_out: Vec<f64>,
    chol_in: Vec<f64>,
    logdet_in: Vec<f64>,
    gain: Vec<f64>,
    cond_cov: Vec<f64>,
    // scratch
    sii: Vec<f64>,
    linv_in: Vec<f64>,
    z: Vec<f64>,
    // outputs of a step
    h: Vec<f64>,
    mean_i: Vec<f64>,
    mean: Vec<f64>,
    cov: Vec<f64>,
    frames_set: bool,
}

impl Product {
    /// The product of `model`'s components (checked).
    pub fn new(model: &TpGmm) -> Result<Product, GmrError> {
        model.check().map_err(GmrError)?;
        let (k, d, p) = (model.components, model.dim, model.frames);
        Ok(Product {
            k,
            d,
            p,
            sigma: model.sigma.clone(),
            mu: model.mu.clone(),
            mu_hat: vec![0.0; k * d],
            sigma_hat: vec![0.0; k * d * d],
            s: vec![0.0; d * d],
            l: vec![0.0; d * d],
            li: vec![0.0; d * d],
            prec: vec![0.0; d * d],
            lam: vec![0.0; d * d],
            eta: vec![0.0; d],
            m: vec![0.0; d],
            pm: vec![0.0; d],
        })
    }

    /// The frames of the step: `a` P×D×D and `b` P×D, row-major (as [`crate::TaskData`]
    /// holds them).
    pub fn set_frames(&mut self, a: &[f64], b: &[f64]) -> Result<(), GmrError> {
        let (k, d, p) = (self.k, self.d, self.p);
        if a.len() != p * d * d || b.len() != p * d {
            return Err(GmrError(format!(
                "frames of {} and {} values; the model has P = {p} frames of D = {d}: expected A of {} and b of {}",
                a.len(),
                b.len(),
                p * d * d,
                p * d
            )));
        }
        if !a.iter().chain(b).all(|v| v.is_finite()) {
            return Err(GmrError("a frame holds a NaN or an infinity".into()));
        }
        let dd = d * d;
        for i in 0..k {
            self.lam.iter_mut().for_each(|v| *v = 0.0);
            self.eta.iter_mut().for_each(|v| *v = 0.0);
            for j in 0..p {
                let aj = &a[j * dd..(j + 1) * dd];
                let sig = &self.sigma[(i * p + j) * dd..(i * p + j + 1) * dd];
                let mu = &self.mu[(i * p + j) * d..(i * p + j + 1) * d];
                // S = A (Σ Aᵀ), m = A µ + b: two D³ products (Σ Aᵀ into `prec`, free here)
                for t in 0..d {
                    for c in 0..d {
                        self.prec[t * d + c] = (0..d).map(|u| sig[t * d + u] * aj[c * d + u]).sum();
                    }
                }
                for r in 0..d {
                    for c in 0..d {
                        self.s[r * d + c] = (0..d).map(|t| aj[r * d + t] * self.prec[t * d + c]).sum();
                    }
                    self.m[r] = b[j * d + r] + (0..d).map(|t| aj[r * d + t] * mu[t]).sum::<f64>();
                }
                cholesky(&self.s, d, &mut self.l)
                    .map_err(|_| GmrError(format!("frame {j} makes component {i}'s covariance singular (A_j is singular?)")))?;
                lower_inverse(&self.l, d, &mut self.li);
                // S⁻¹ = L⁻ᵀ L⁻¹
                for r in 0..d {
                    for c in 0..d {
                        self.prec[r * d + c] = (r.max(c)..d).map(|t| self.li[t * d + r] * self.li[t * d + c]).sum();
                    }
                }
                for r in 0..d {
                    self.pm[r] = (0..d).map(|c| self.prec[r * d + c] * self.m[c]).sum();
                }
                for v in 0..dd {
                    self.lam[v] += self.prec[v];
                }
                for r in 0..d {
                    self.eta[r] += self.pm[r];
                }
            }
            // Σ̂ = Λ⁻¹, µ̂ = Σ̂ η
            cholesky(&self.lam, d, &mut self.l).map_err(|_| GmrError(format!("component {i}'s product is degenerate")))?;
            lower_inverse(&self.l, d, &mut self.li);
            let sh = &mut self.sigma_hat[i * dd..(i + 1) * dd];
            for r in 0..d {
                for c in 0..d {
                    sh[r * d + c] = (r.max(c)..d).map(|t| self.li[t * d + r] * self.li[t * d + c]).sum();
                }
            }
            for r in 0..d {
                self.mu_hat[i * d + r] = (0..d).map(|c| sh[r * d + c] * self.eta[c]).sum();
            }
        }
        Ok(())
    }

    /// µ̂_i for the frames set (D values).
    pub fn mu_hat(&self, i: usize) -> &[f64] {
        &self.mu_hat[i * self.d..(i + 1) * self.d]
    }
    /// Σ̂_i for the frames set (D×D, row-major).
    pub fn sigma_hat(&self, i: usize) -> &[f64] {
        &self.sigma_hat[i * self.d * self.d..(i + 1) * self.d * self.d]
    }
}

impl Gmr {
    /// A regression of `model` on the variables `inputs` (indices into ξ, at least one,
    /// each once); the outputs are the other variables, in order.
    pub fn new(model: &TpGmm, inputs: &[usize]) -> Result<Gmr, GmrError> {
        model.check().map_err(GmrError)?;
        let (k, d) = (model.components, model.dim);
        if inputs.is_empty() {
            return Err(GmrError("no input variable; expected at least one (time, by default)".into()));
        }
        for (n, &i) in inputs.iter().enumerate() {
            if i >= d {
                return Err(GmrError(format!("input variable {i} is out of range: the model has D = {d} (variables 0 … {})", d - 1)));
            }
            if inputs[..n].contains(&i) {
                return Err(GmrError(format!("input variable {i} ({}) is named twice", model.variables[i])));
            }
        }
        if inputs.len() >= d {
            return Err(GmrError(format!("every variable of the model is an input (D = {d}); expected at least one output")));
        }
        let outputs: Vec<usize> = (0..d).filter(|c| !inputs.contains(c)).collect();
        let (ni, no) = (inputs.len(), outputs.len());
        Ok(Gmr {
            k,
            log_priors: model.priors.iter().map(|&v| if v > 0.0 { v.ln() } else { f64::NEG_INFINITY }).collect(),
            product: Product::new(model)?,
            mu_in: vec![0.0; k * ni],
            mu_out: vec![0.0; k * no],
            chol_in: vec![0.0; k * ni * ni],
            logdet_in: vec![0.0; k],
            gain: vec![0.0; k * no * ni],
            cond_cov: vec![0.0; k * no * no],
            sii: vec![0.0; ni * ni],
            linv_in: vec![0.0; ni * ni],
            z: vec![0.0; ni.max(no)],
            h: vec![0.0; k],
            mean_i: vec![0.0; k * no],
            mean: vec![0.0; no],
            cov: vec![0.0; no * no],
            frames_set: false,
            inputs: inputs.to_vec(),
            outputs,
        })
    }

    /// The input variables' indices.
    pub fn inputs(&self) -> &[usize] {
        &self.inputs
    }
    /// The output variables' indices, in order.
    pub fn outputs(&self) -> &[usize] {
        &self.outputs
    }

    /// The frames of the situation: `a` P×D×D and `b` P×D, row-major (as
    /// [`crate::TaskData`] holds them). Computes Eq. (1)'s product and the conditioning's
    /// constant parts.
    pub fn set_frames(&mut self, a: &[f64], b: &[f64]) -> Result<(), GmrError> {
        self.frames_set = false;
        self.product.set_frames(a, b)?;
        for i in 0..self.k {
            self.condition_parts(i)?;
        }
        self.frames_set = true;
        Ok(())
    }

    /// µ̂_I, µ̂_O, chol(Σ̂_II), G and Σ_O|I of component i.
    fn condition_parts(&mut self, i: usize) -> Result<(), GmrError> {
        let (d, ni, no) = (self.product.d, self.inputs.len(), self.outputs.len());
        let sh = self.product.sigma_hat(i);
        let mh = self.product.mu_hat(i);
        for (a, &r) in self.inputs.iter().enumerate() {
            self.mu_in[i * ni + a] = mh[r];
            for (b, &c) in self.inputs.iter().enumerate() {
                self.sii[a * ni + b] = sh[r * d + c];
            }
        }
        for (a, &r) in self.outputs.iter().enumerate() {
            self.mu_out[i * no + a] = mh[r];
        }
        let l = &mut self.chol_in[i * ni * ni..(i + 1) * ni * ni];
        cholesky(&self.sii, ni, l).map_err(|_| GmrError(format!("component {i}'s input covariance is not positive definite")))?;
        self.logdet_in[i] = chol_logdet(l, ni);
        lower_inverse(l, ni, &mut self.linv_in);
        // G = Σ̂_OI Σ̂_II⁻¹ = Σ̂_OI L⁻ᵀ L⁻¹
        for (a, &r) in self.outputs.iter().enumerate() {
            for bcol in 0..ni {
                let mut g = 0.0;
                for (c, &cc) in self.inputs.iter().enumerate() {
                    // (Σ̂_II⁻¹)[c][bcol]
                    let inv: f64 = (c.max(bcol)..ni).map(|t| self.linv_in[t * ni + c] * self.linv_in[t * ni + bcol]).sum();
                    g += sh[r * d + cc] * inv;
                }
                self.gain[(i * no + a) * ni + bcol] = g;
            }
        }
        // Σ_O|I = Σ̂_OO − G Σ̂_IO
        for (a, &r) in self.outputs.iter().enumerate() {
            for (b, &c) in self.outputs.iter().enumerate() {
                let mut v = sh[r * d + c];
                for (e, &ce) in self.inputs.iter().enumerate() {
                    v -= self.gain[(i * no + a) * ni + e] * sh[ce * d + c];
                }
                self.cond_cov[(i * no + a) * no + b] = v;
            }
        }
        Ok(())
    }

    /// Conditions on the input variables' values `x_in` (in the order of `inputs`): the
    /// outputs' mean and covariance, and the components' weights h_i.
    pub fn step(&mut self, x_in: &[f64]) -> Result<(), GmrError> {
        let (k, ni, no) = (self.k, self.inputs.len(), self.outputs.len());
        if !self.frames_set {
            return Err(GmrError("no frames set: call set_frames first".into()));
        }
        if x_in.len() != ni {
            return Err(GmrError(format!("{} input values; the regression has {ni} input variable(s)", x_in.len())));
        }
        if !x_in.iter().all(|v| v.is_finite()) {
            return Err(GmrError("an input value is a NaN or an infinity".into()));
        }
        let mut best = f64::NEG_INFINITY;
        for i in 0..k {
            for a in 0..ni {
                self.z[a] = x_in[a] - self.mu_in[i * ni + a];
            }
            // µ_i,O|I = µ̂_O + G (x_I − µ̂_I), before z is solved in place
            for a in 0..no {
                let g = &self.gain[(i * no + a) * ni..(i * no + a + 1) * ni];
                self.mean_i[i * no + a] = self.mu_out[i * no + a] + g.iter().zip(&self.z[..ni]).map(|(g, z)| g * z).sum::<f64>();
            }
            forward_solve(&self.chol_in[i * ni * ni..(i + 1) * ni * ni], ni, &mut self.z[..ni]);
            let quad: f64 = self.z[..ni].iter().map(|v| v * v).sum();
            let lp = self.log_priors[i] - 0.5 * (quad + self.logdet_in[i] + ni as f64 * LOG_2PI);
            self.h[i] = lp;
            best = best.max(lp);
        }
        if !best.is_finite() {
            return Err(GmrError("no component has weight at this input".into()));
        }
        let mut total = 0.0;
        for h in self.h.iter_mut() {
            *h = (*h - best).exp();
            total += *h;
        }
        for h in self.h.iter_mut() {
            *h /= total;
        }
        self.mean.iter_mut().for_each(|v| *v = 0.0);
        self.cov.iter_mut().for_each(|v| *v = 0.0);
        for i in 0..k {
            let h = self.h[i];
            for a in 0..no {
                self.mean[a] += h * self.mean_i[i * no + a];
            }
        }
        for i in 0..k {
            let h = self.h[i];
            if h == 0.0 {
                continue;
            }
            let mi = &self.mean_i[i * no..(i + 1) * no];
            let cc = &self.cond_cov[i * no * no..(i + 1) * no * no];
            for a in 0..no {
                // around the mixture's mean: Σ h_i (Σ_i + (µ_i − µ)(µ_i − µ)ᵀ), the same
                // value as the formula above without its cancellation
                let da = mi[a] - self.mean[a];
                for b in 0..no {
                    self.cov[a * no + b] += h * (cc[a * no + b] + da * (mi[b] - self.mean[b]));
                }
            }
        }
        Ok(())
    }

    /// The outputs' conditional mean, after a step (in the order of [`Gmr::outputs`]).
    pub fn mean(&self) -> &[f64] {
        &self.mean
    }
    /// The outputs' conditional covariance, row-major, after a step.
    pub fn cov(&self) -> &[f64] {
        &self.cov
    }
    /// The components' weights h_i at the last input.
    pub fn activations(&self) -> &[f64] {
        &self.h
    }
    /// The product of Eq. (1) for the frames set.
    pub fn product(&self) -> &Product {
        &self.product
    }
}

/// A retrieved trajectory: at each step, the outputs' mean and covariance.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Retrieved {
    /// The output variables' indices.
    pub outputs: Vec<usize>,
    /// The mean, steps × outputs.
    pub mean: Vec<f64>,
    /// The covariance, steps × outputs × outputs.
    pub cov: Vec<f64>,
}

/// Retrieves the outputs at every step of `data` (its frames, and its ξ for the input
/// values) from `model`: the frames are set again only where they change.
pub fn retrieve(model: &TpGmm, inputs: &[usize], data: &crate::TaskData) -> Result<Retrieved, GmrError> {
    if data.dim != model.dim || data.frames != model.frames {
        return Err(GmrError(format!(
            "the frames are for D = {} and P = {}; the model has D = {} and P = {}",
            data.dim, data.frames, model.dim, model.frames
        )));
    }
    let mut g = Gmr::new(model, inputs)?;
    let no = g.outputs().len();
    let mut out = Retrieved {
        outputs: g.outputs().to_vec(),
        mean: Vec::with_capacity(data.len() * no),
        cov: Vec::with_capacity(data.len() * no * no),
    };
    let mut x_in = vec![0.0; inputs.len()];
    for n in 0..data.len() {
        let (a, b) = data.frames_at(n);
        // consecutive steps that share frames share their entry
        if n == 0 || data.frame_of[n - 1] != data.frame_of[n] {
            g.set_frames(a, b).map_err(|e| GmrError(format!("step {n}: {e}")))?;
        }
        let xi = data.xi_at(n);
        for (v, &i) in x_in.iter_mut().zip(inputs) {
            *v = xi[i];
        }
        g.step(&x_in).map_err(|e| GmrError(format!("step {n}: {e}")))?;
        out.mean.extend_from_slice(g.mean());
        out.cov.extend_from_slice(g.cov());
    }
    Ok(out)
}

/// The input variables named by `spec` (comma-separated: a variable's name in the model,
/// `xi_C`, or an index), saying what the model has where one is not found.
pub fn input_variables(model: &TpGmm, spec: &str) -> Result<Vec<usize>, GmrError> {
    let mut out = vec![];
    for name in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let found = model
            .variables
            .iter()
            .position(|v| v == name)
            .or_else(|| name.strip_prefix("xi_").unwrap_or(name).parse::<usize>().ok().filter(|&c| c < model.dim));
        match found {
            Some(c) => out.push(c),
            None => {
                return Err(GmrError(format!(
                    "the model has no variable `{name}` (its variables: {}); name the inputs by name, xi_C or index, such as `--input {}`",
                    model.variables.join(", "),
                    model.variables[0]
                )))
            }
        }
    }
    if out.is_empty() {
        return Err(GmrError(format!("no input variable named in `{spec}`")));
    }
    Ok(out)
}

/// Reads the frames of a new situation from a CSV file laid out as a demonstration's
/// (`t`, `A{j}_{r}_{c}`, `b{j}_{r}`), with a `xi_C` column for each input variable C, or
/// for an input named `t`, the `t` column; other `xi_*` columns are ignored (so a
/// demonstration's file is a frames file). Into a [`crate::TaskData`] whose ξ holds the
/// inputs (the other variables 0).
pub fn read_frames_csv(path: &std::path::Path, model: &TpGmm, inputs: &[usize]) -> Result<crate::TaskData, crate::data::DataError> {
    use crate::data::DataError;
    let name = path.display().to_string();
    let err = |row: Option<usize>, column: Option<String>, message: String| DataError { file: name.clone(), row, column, message };
    let text = std::fs::read_to_string(path).map_err(|e| err(None, None, format!("cannot read: {e}")))?;
    let mut rdr = csv::ReaderBuilder::new().has_headers(true).flexible(false).trim(csv::Trim::All).from_reader(text.as_bytes());
    let headers = rdr.headers().map_err(|e| err(Some(1), None, format!("cannot read the header row: {e}")))?.clone();
    let col = |h: &str| headers.iter().position(|x| x == h);
    let (d, p) = (model.dim, model.frames);
    let mut wanted: Vec<String> = vec!["t".into()];
    wanted.extend(crate::data::frame_columns(d, p));
    let frame_cols = wanted.len();
    for &c in inputs {
        let own = format!("xi_{c}");
        if col(&own).is_some() || model.variables[c] != "t" {
            wanted.push(own);
        } else {
            wanted.push("t".into());
        }
    }
    let mut cols = Vec::with_capacity(wanted.len());
    for w in &wanted {
        match col(w) {
            Some(i) => cols.push(i),
            None => {
                return Err(err(
                    Some(1),
                    Some(w.clone()),
                    format!("missing; a frames file for D = {d} and P = {p} has t, A{{j}}_{{r}}_{{c}}, b{{j}}_{{r}} and a xi_C column for each input variable"),
                ))
            }
        }
    }
    let mut data = crate::TaskData::new(d, p);
    let (mut t, mut xi, mut a, mut b, mut rows) = (vec![], vec![], vec![], vec![], vec![]);
    for (k, rec) in rdr.records().enumerate() {
        let line = k + 2;
        let vals = crate::data::row_values(rec, &wanted, &cols, line, &name)?;
        t.push(vals[0]);
        let mut o = 1;
        for _ in 0..p {
            a.extend_from_slice(&vals[o..o + d * d]);
            o += d * d;
            b.extend_from_slice(&vals[o..o + d]);
            o += d;
        }
        let mut x = vec![0.0; d];
        for (n, &c) in inputs.iter().enumerate() {
            x[c] = vals[frame_cols + n];
        }
        xi.extend_from_slice(&x);
        rows.push(line);
    }
    if t.is_empty() {
        return Err(err(Some(2), None, "no data rows after the header".into()));
    }
    data.push_demo(&name, &t, &xi, &a, &b, Some(&rows))?;
    Ok(data)
}

/// The retrieved trajectory as CSV: `t`, `mean_<var>` for each output variable, then
/// `cov_<a>_<b>` for the upper triangle of the covariance (the diagonal included).
pub fn trajectory_csv(model: &TpGmm, t: &[f64], r: &Retrieved) -> String {
    let no = r.outputs.len();
    let names: Vec<&str> = r.outputs.iter().map(|&c| model.variables[c].as_str()).collect();
    let mut s = String::from("t");
    for n in &names {
        s.push_str(&format!(",mean_{n}"));
    }
    for a in 0..no {
        for b in a..no {
            s.push_str(&format!(",cov_{}_{}", names[a], names[b]));
        }
    }
    s.push('\n');
    for (n, tn) in t.iter().enumerate() {
        s.push_str(&format!("{tn}"));
        for v in &r.mean[n * no..(n + 1) * no] {
            s.push_str(&format!(",{v}"));
        }
        let c = &r.cov[n * no * no..(n + 1) * no * no];
        for a in 0..no {
            for b in a..no {
                s.push_str(&format!(",{}", c[a * no + b]));
            }
        }
        s.push('\n');
    }
    s
}
