//! Fits the coefficients of [`AnalyticAero`] to a `C_p` table (by default the benchmark's
//! `../shared/benchmark/cp_table.csv`) and prints them for pasting into `AnalyticAero::SHIPPED`.
//!
//! ```text
//! cargo run --release -p turbine --example fit_aero [-- OPTIONS]
//!   --table PATH            C_p (or C_q) table to fit, default the benchmark's cp_table.csv
//!   --starts N              unconstrained starts (default 8)
//!   --operating-weight W    weight of operating-region cells (default 4)
//!   --unconstrained         skip the monotonicity stage
//! ```
//!
//! Method (plain Rust, no dependencies): weighted nonlinear least squares solved by
//! Levenberg–Marquardt with a forward-difference Jacobian, evaluated through
//! `AnalyticAero::from_coefficients(..).cp(..)` so the fit uses exactly the shipped formula.
//!
//! 0. The table has no data below λ = 1; `C_q(0, β)` is anchored (weight 1) to the linear
//!    extrapolation of the table's `C_q` from its first two rows, so standstill stays sane.
//! 1. Unconstrained stage, from the textbook Heier coefficients (other terms zero) and
//!    `--starts − 1` deterministic random perturbations of them: cells of the operating region
//!    (λ ∈ [3, 13], β ∈ [−2°, 30°]) weigh `--operating-weight`, the others 1, and a penalty pins
//!    `C_p,max` to the table's 0.4554.
//! 2. Constrained stage (skipped with `--unconstrained`): the simulator needs `C_p` to fall with
//!    β for β ≥ 0 at λ ∈ [3, 9]. The benchmark table does not (it rises with β at λ ≤ 5.5, the
//!    stalled rotor, and up to β ≈ 0.6° at λ = 9), so those rows are replaced by their isotonic
//!    (non-increasing in β) regression, hinge penalties enforce a strict decrease on a 0.25 grid
//!    and keep `C_p,max` at β > −1°, and their weight is raised stepwise (continuation) from each
//!    of the four best unconstrained fits; of these, the one whose worse RMS (whole table or
//!    operating region) is smallest is printed.
//!
//! The run is deterministic; it takes a few minutes in release mode.

use std::error::Error;
use std::path::PathBuf;

use turbine::{AeroTable, AnalyticAero, CoefficientKind};

const N: usize = AnalyticAero::COEFFICIENT_COUNT;
/// Fit-space indices whose coefficient is the square of the parameter (kept ≥ 0).
const SQUARED: [usize; 2] = [5, 12];
/// Fit-space indices of step and logistic rates, mapped to `(0, MAX_RATE)` so no step becomes a
/// jump.
const RATES: [usize; 3] = [8, 11, 28];
/// Largest rate of a smooth step or of the logistic [1/deg].
const MAX_RATE: f64 = 2.0;
/// Default weight of the operating-region cells (the others weigh 1).
const OPERATING_WEIGHT: f64 = 4.0;
const PEAK_WEIGHT: f64 = 300.0;
const TABLE_CP_MAX: f64 = 0.4554;
/// Constrained continuation starts from this many of the best unconstrained fits.
const CONTINUATIONS: usize = 4;

fn in_operating_region(lambda: f64, pitch_deg: f64) -> bool {
    (3.0..=13.0).contains(&lambda) && (-2.0..=30.0).contains(&pitch_deg)
}

fn coefficients(theta: &[f64; N]) -> [f64; N] {
    let mut c = *theta;
    for i in SQUARED {
        c[i] = theta[i] * theta[i];
    }
    for i in RATES {
        let t2 = theta[i] * theta[i];
        c[i] = MAX_RATE * t2 / (1.0 + t2);
    }
    c
}

fn model(theta: &[f64; N]) -> AnalyticAero {
    AnalyticAero::from_coefficients(coefficients(theta))
}

/// Starting point: the textbook Heier coefficients; every other term neutral.
fn initial_guess() -> [f64; N] {
    let mut t = [0.0; N];
    t[..5].copy_from_slice(&[0.5176, 116.0, 0.4, 5.0, 21.0]); // c1..c5
    t[5] = 0.28; // √k_λ, k_λ ≈ 0.08 /deg
    t[6..9].copy_from_slice(&[0.035, 0.5, 1.0]); // step S: depth, centre, rate 1 /deg
    t[9..12].copy_from_slice(&[0.0, 0.5, 1.0]); // step S₂
    t[12] = 0.3; // λ₀
    t[13] = 0.0068; // q₀(0): Heier's 0.0068 λ
    t[23] = 0.0011; // drag d₀
    t[27..29].copy_from_slice(&[38.0, 0.23]); // logistic centre, rate ≈ 0.1 /deg
    t[31] = 0.008; // logistic weight in the drag
    t
}

struct Point {
    lambda: f64,
    pitch_deg: f64,
    target: f64,
    weight: f64,
}

struct Problem {
    points: Vec<Point>,
    /// `(β, C_q)` anchors at standstill (λ = 0), see [`standstill_anchors`].
    standstill: Vec<(f64, f64)>,
    monotone_weight: f64,
}

impl Problem {
    fn residuals(&self, theta: &[f64; N], out: &mut Vec<f64>) {
        let m = model(theta);
        out.clear();
        out.extend(
            self.points
                .iter()
                .map(|p| p.weight * (m.cp(p.lambda, p.pitch_deg) - p.target)),
        );
        let mut peak = f64::MIN;
        for il in 0..=30 {
            for ib in 0..=40 {
                let cp = m.cp(7.0 + 0.1 * f64::from(il), -2.0 + 0.1 * f64::from(ib));
                peak = peak.max(cp);
            }
        }
        out.push(PEAK_WEIGHT * (peak - TABLE_CP_MAX));
        out.extend(
            self.standstill
                .iter()
                .map(|&(pitch, cq)| m.cq(0.0, pitch) - cq),
        );
        if self.monotone_weight > 0.0 {
            let w = self.monotone_weight;
            // Strictly falling with β for β ∈ [0°, 30°] at λ ∈ [3, 9] (and a little beyond).
            for il in 0..=25 {
                let lambda = 3.0 + 0.25 * f64::from(il);
                let mut previous = m.cp(lambda, 0.0);
                for ib in 1..=120 {
                    let cp = m.cp(lambda, 0.25 * f64::from(ib));
                    out.push(w * (cp - previous + 5e-5).max(0.0));
                    previous = cp;
                }
            }
            // Rising with β for β ∈ [−2°, −1°] near the optimum: keeps C_p,max at β > −1°.
            for il in 0..=3 {
                let lambda = 7.75 + 0.25 * f64::from(il);
                let mut previous = m.cp(lambda, -2.0);
                for ib in 1..=4 {
                    let cp = m.cp(lambda, -2.0 + 0.25 * f64::from(ib));
                    out.push(w * (previous - cp + 1e-4).max(0.0));
                    previous = cp;
                }
            }
        }
    }

    fn cost(&self, theta: &[f64; N], buffer: &mut Vec<f64>) -> f64 {
        self.residuals(theta, buffer);
        let cost: f64 = buffer.iter().map(|r| r * r).sum();
        if cost.is_finite() {
            cost
        } else {
            f64::INFINITY
        }
    }
}

/// Solves `a x = b` by Gaussian elimination with partial pivoting; `None` if singular.
fn solve(mut a: Vec<[f64; N]>, mut b: [f64; N]) -> Option<[f64; N]> {
    for k in 0..N {
        let pivot = (k..N).max_by(|&i, &j| a[i][k].abs().total_cmp(&a[j][k].abs()))?;
        if a[pivot][k].abs() < 1e-300 {
            return None;
        }
        a.swap(k, pivot);
        b.swap(k, pivot);
        let pivot_row = a[k];
        let pivot_b = b[k];
        for (row, bi) in a.iter_mut().zip(b.iter_mut()).skip(k + 1) {
            let f = row[k] / pivot_row[k];
            for (x, p) in row[k..].iter_mut().zip(&pivot_row[k..]) {
                *x -= f * p;
            }
            *bi -= f * pivot_b;
        }
    }
    let mut x = [0.0; N];
    for k in (0..N).rev() {
        let tail: f64 = (k + 1..N).map(|j| a[k][j] * x[j]).sum();
        x[k] = (b[k] - tail) / a[k][k];
    }
    Some(x)
}

/// Levenberg–Marquardt from `start`; returns the parameters and the cost.
fn levenberg_marquardt(problem: &Problem, start: [f64; N], iterations: usize) -> ([f64; N], f64) {
    let mut theta = start;
    let (mut r, mut shifted, mut scratch) = (Vec::new(), Vec::new(), Vec::new());
    let mut cost = problem.cost(&theta, &mut r);
    let mut mu = 1e-3;
    for _ in 0..iterations {
        problem.residuals(&theta, &mut r);
        let m = r.len();
        let mut jacobian = vec![vec![0.0; m]; N];
        for (k, column) in jacobian.iter_mut().enumerate() {
            let h = 1e-7 * theta[k].abs().max(1e-4);
            let mut probe = theta;
            probe[k] += h;
            problem.residuals(&probe, &mut shifted);
            for (entry, (a, b)) in column.iter_mut().zip(shifted.iter().zip(&r)) {
                *entry = (a - b) / h;
            }
        }
        let mut jtj = vec![[0.0; N]; N];
        let mut jtr = [0.0; N];
        for a in 0..N {
            for b in a..N {
                let s: f64 = jacobian[a]
                    .iter()
                    .zip(&jacobian[b])
                    .map(|(x, y)| x * y)
                    .sum();
                jtj[a][b] = s;
                jtj[b][a] = s;
            }
            jtr[a] = jacobian[a].iter().zip(&r).map(|(x, y)| x * y).sum();
        }
        let mut improved = false;
        for _ in 0..30 {
            let mut damped = jtj.clone();
            for (k, row) in damped.iter_mut().enumerate() {
                row[k] += mu * (jtj[k][k] + 1e-12);
            }
            if let Some(step) = solve(damped, jtr.map(|g| -g)) {
                let mut candidate = theta;
                for (c, s) in candidate.iter_mut().zip(step) {
                    *c += s;
                }
                let candidate_cost = problem.cost(&candidate, &mut scratch);
                if candidate_cost < cost {
                    let relative = (cost - candidate_cost) / cost;
                    theta = candidate;
                    cost = candidate_cost;
                    mu = (mu / 3.0).max(1e-12);
                    improved = true;
                    if relative < 1e-12 {
                        return (theta, cost);
                    }
                    break;
                }
            }
            mu *= 4.0;
        }
        if !improved {
            break;
        }
    }
    (theta, cost)
}

/// xorshift64: deterministic perturbations of the starting point.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Non-increasing least-squares fit of `y` (pool-adjacent-violators).
fn isotonic_non_increasing(y: &[f64]) -> Vec<f64> {
    let mut blocks: Vec<(f64, usize)> = Vec::new();
    for &v in y {
        blocks.push((v, 1));
        while let [.., (v1, n1), (v2, n2)] = blocks[..] {
            if v1 >= v2 {
                break;
            }
            blocks.truncate(blocks.len() - 2);
            let n = n1 + n2;
            blocks.push(((v1 * n1 as f64 + v2 * n2 as f64) / n as f64, n));
        }
    }
    blocks
        .into_iter()
        .flat_map(|(v, n)| std::iter::repeat_n(v, n))
        .collect()
}

/// The table has no row below λ = 1, so nothing would tie `C_q` at standstill: anchor `C_q(0, β)`
/// to the linear extrapolation of the table's `C_q` from its first two rows.
fn standstill_anchors(table: &AeroTable) -> Vec<(f64, f64)> {
    let lambdas = table.tip_speed_ratios();
    let (l0, l1) = (lambdas[0], lambdas[1]);
    table
        .pitches_deg()
        .iter()
        .map(|&pitch| {
            let (q0, q1) = (table.cq(l0, pitch), table.cq(l1, pitch));
            (pitch, q0 - l0 / (l1 - l0) * (q1 - q0))
        })
        .collect()
}

fn points(table: &AeroTable, monotone_targets: bool, operating_weight: f64) -> Vec<Point> {
    let lambdas = table.tip_speed_ratios();
    let pitches = table.pitches_deg();
    let mut targets: Vec<Vec<f64>> = (0..lambdas.len())
        .map(|i| {
            (0..pitches.len())
                .map(|j| table.cp(lambdas[i], pitches[j]))
                .collect()
        })
        .collect();
    if monotone_targets {
        let columns: Vec<usize> = (0..pitches.len())
            .filter(|&j| (0.0..=30.0).contains(&pitches[j]))
            .collect();
        for (i, row) in targets.iter_mut().enumerate() {
            if (3.0..=9.0).contains(&lambdas[i]) {
                let y: Vec<f64> = columns.iter().map(|&j| row[j]).collect();
                for (&j, v) in columns.iter().zip(isotonic_non_increasing(&y)) {
                    row[j] = v;
                }
            }
        }
    }
    let mut out = Vec::new();
    for (i, &lambda) in lambdas.iter().enumerate() {
        for (j, &pitch_deg) in pitches.iter().enumerate() {
            let weight = if in_operating_region(lambda, pitch_deg) {
                operating_weight
            } else {
                1.0
            };
            out.push(Point {
                lambda,
                pitch_deg,
                target: targets[i][j],
                weight,
            });
        }
    }
    out
}

/// RMS distance from the table over the whole table and over the operating region.
fn rms(table: &AeroTable, m: &AnalyticAero) -> (f64, f64) {
    let (mut n, mut se, mut n_op, mut se_op) = (0.0, 0.0, 0.0, 0.0);
    for &lambda in table.tip_speed_ratios() {
        for &pitch in table.pitches_deg() {
            let e = m.cp(lambda, pitch) - table.cp(lambda, pitch);
            n += 1.0;
            se += e * e;
            if in_operating_region(lambda, pitch) {
                n_op += 1.0;
                se_op += e * e;
            }
        }
    }
    ((se / n).sqrt(), (se_op / n_op).sqrt())
}

/// Selection among constrained fits: the worse of the whole-table and the operating-region RMS.
fn score(table: &AeroTable, m: &AnalyticAero) -> f64 {
    let (whole, operating) = rms(table, m);
    whole.max(operating)
}

fn report(table: &AeroTable, m: &AnalyticAero) {
    let (mut n, mut se, mut max, mut n_op, mut se_op, mut max_op) =
        (0, 0.0, 0.0f64, 0, 0.0, 0.0f64);
    for &lambda in table.tip_speed_ratios() {
        for &pitch in table.pitches_deg() {
            let e = m.cp(lambda, pitch) - table.cp(lambda, pitch);
            n += 1;
            se += e * e;
            max = max.max(e.abs());
            if in_operating_region(lambda, pitch) {
                n_op += 1;
                se_op += e * e;
                max_op = max_op.max(e.abs());
            }
        }
    }
    let mut best = (f64::MIN, 0.0, 0.0);
    for il in 0..=1200 {
        for ib in 0..=640 {
            let (lambda, pitch) = (1.0 + 0.01 * f64::from(il), -2.0 + 0.05 * f64::from(ib));
            let cp = m.cp(lambda, pitch);
            if cp > best.0 {
                best = (cp, lambda, pitch);
            }
        }
    }
    let (mut rise, mut rise_at) = (f64::MIN, (0.0, 0.0));
    for il in 0..=120 {
        let lambda = 3.0 + 0.05 * f64::from(il);
        for ib in 0..600 {
            let pitch = 0.05 * f64::from(ib);
            let step = m.cp(lambda, pitch + 0.05) - m.cp(lambda, pitch);
            if step > rise {
                (rise, rise_at) = (step, (lambda, pitch));
            }
        }
    }
    let low_at_optimum = (0..=300)
        .map(|k| m.cp(6.0 + 0.01 * f64::from(k), 0.0))
        .fold(f64::INFINITY, f64::min);
    let (mut a, mut b) = (10.0, 40.0);
    for _ in 0..60 {
        let mid = 0.5 * (a + b);
        if m.cp(3.9, mid) > 0.063 {
            a = mid;
        } else {
            b = mid;
        }
    }
    let standstill = table
        .pitches_deg()
        .iter()
        .map(|&pitch| m.cq(0.0, pitch).abs())
        .fold(0.0, f64::max);
    println!(
        "  min C_p(λ ∈ [6, 9], β = 0) = {low_at_optimum:.4} (must be > 0.35); \
         C_p(3.9, β) = 0.063 at β = {a:.2}°; max |C_q(0, β)| = {standstill:.4}"
    );
    println!(
        "  RMS {:.4} whole table ({n} cells), {:.4} operating region ({n_op} cells); \
         max |error| {max:.4} / {max_op:.4}",
        (se / f64::from(n)).sqrt(),
        (se_op / f64::from(n_op)).sqrt()
    );
    println!(
        "  C_p,max {:.4} at λ = {:.2}, β = {:.2}°; largest change of C_p per 0.05° of β for \
         β ≥ 0, λ ∈ [3, 9]: {rise:+.2e} at λ = {:.2}, β = {:.2}° (must be < 0)",
        best.0, best.1, best.2, rise_at.0, rise_at.1
    );
}

fn main() -> Result<(), Box<dyn Error>> {
    let mut path = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../shared/benchmark/cp_table.csv"
    ));
    let mut starts = 8;
    let mut constrained = true;
    let mut operating_weight = OPERATING_WEIGHT;
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--table" => path = args.next().ok_or("--table needs a path")?.into(),
            "--starts" => starts = args.next().ok_or("--starts needs a number")?.parse()?,
            "--unconstrained" => constrained = false,
            "--operating-weight" => {
                operating_weight = args
                    .next()
                    .ok_or("--operating-weight needs a number")?
                    .parse()?;
            }
            other => return Err(format!("unknown argument `{other}`").into()),
        }
    }
    let table = AeroTable::load(&path, None)?;
    if table.kind() != CoefficientKind::Cp {
        eprintln!("note: {} holds C_q; fitting λ·C_q", path.display());
    }
    println!("fitting to {}", path.display());

    let mut problem = Problem {
        points: points(&table, false, operating_weight),
        standstill: standstill_anchors(&table),
        monotone_weight: 0.0,
    };
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let base = initial_guess();
    let mut fits: Vec<([f64; N], f64)> = Vec::new();
    for start in 0..starts.max(1) {
        let mut theta = base;
        if start > 0 {
            for t in &mut theta {
                *t = if *t == 0.0 {
                    0.01 * (rng.uniform() - 0.5)
                } else {
                    *t * (1.0 + 0.6 * (rng.uniform() - 0.5))
                };
            }
        }
        let (theta, cost) = levenberg_marquardt(&problem, theta, 400);
        println!("start {start}: cost {cost:.6}");
        fits.push((theta, cost));
    }
    fits.sort_by(|a, b| a.1.total_cmp(&b.1));
    let mut best = fits[0];
    println!("unconstrained fit:");
    report(&table, &model(&best.0));

    if constrained {
        // Continuation from the best unconstrained fits; keep the constrained one whose worse
        // RMS (whole table or operating region) is smallest.
        problem.points = points(&table, true, operating_weight);
        let mut constrained_best: Option<([f64; N], f64)> = None;
        for (rank, &(theta, _)) in fits.iter().take(CONTINUATIONS).enumerate() {
            let mut fit = (theta, f64::INFINITY);
            for weight in [10.0, 100.0, 1000.0, 3000.0, 10000.0, 100_000.0] {
                problem.monotone_weight = weight;
                fit = levenberg_marquardt(&problem, fit.0, 400);
            }
            let (whole, operating) = rms(&table, &model(&fit.0));
            println!(
                "constrained from unconstrained fit #{rank}: cost {:.6}, RMS {whole:.4} whole, \
                 {operating:.4} operating region",
                fit.1
            );
            let s = score(&table, &model(&fit.0));
            if constrained_best.is_none_or(|b| s < b.1) {
                constrained_best = Some((fit.0, s));
            }
        }
        if let Some(fit) = constrained_best {
            best = fit;
        }
        println!("constrained fit:");
        report(&table, &model(&best.0));
    }

    println!("\ncoefficients for AnalyticAero::from_coefficients:");
    println!("[");
    for c in coefficients(&best.0) {
        println!("    {c:e},");
    }
    println!("]");
    Ok(())
}
