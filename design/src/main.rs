//! `fdid-design`: offline observer design for the fault-monitoring daemon.
//!
//! ```text
//! fdid-design --model <file> [--gamma G | --minimize-gamma] [--decay-rate A] [--disk C,R]
//!             [--free-n] [--ts 0.01] --out <gains>
//!             [--method joint-6-1-21 [--beta B] [--gamma1 G1] [--gamma2 G2] [--noise-scale K]]
//! ```
//!
//! Reads a model file (`estimation/MODELS.md`), prints the existence analysis (theorem 3.1.1,
//! assumptions 4.1.1–4.1.3: each condition, pass/fail and why), solves the observer LMI the
//! model's class calls for ((3-15), (3-29), (3-42) or (4-13); [`fdid_design::lmis::design`]),
//! or, with `--method joint-6-1-21`, theorem 6.1.1's joint observer-controller LMIs
//! (6-1-21)+(6-1-22) with `K = 0` ([`fdid_design::lmis::design_6_1_21`]; thesis section 7.4),
//! prints the solver's report (problem size, iterations, status), the achieved `γ`, the
//! independent verification margins and the error time constants, discretises the observer
//! exactly at `Ts` ([`estimation::discrete`]: `Φ_i = e^{R_iTs}`, spectral radius per rule) and
//! refuses a design the daemon could not run at `Ts`. The gains file
//! ([`estimation::gains_file`]) is written atomically (temporary file in the same directory,
//! `fsync`, rename) and read back against the model before the tool reports success.
//!
//! Exit status: 0 on success, 1 on any error (bad model file, observer does not exist, LMI
//! infeasible or failing verification, design unusable at `Ts`, I/O), 2 on bad arguments.

use std::fs::{self, OpenOptions};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context as _, Result, bail};
use clap::{Parser, ValueEnum};
use estimation::analysis::Verdict;
use estimation::discrete::{self, SampleCheck};
use estimation::gains_file::{GainsFile, Value, model_hash};
use estimation::model::Model;
use fdid_design::lmis::{self, ClassParams, Design, DesignOptions, Disk, Gamma};

/// Which LMI to solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum MethodArg {
    /// From the model's class: (3-15), (3-29), (3-42), (4-13), (5-3-14), (5-4-15).
    Auto,
    /// Theorem 6.1.1: (6-1-21)+(6-1-22), joint observer-controller of a one-rule stochastic
    /// model, with state feedback K = 0 (the plant must be stable; thesis section 7.4).
    #[value(name = "joint-6-1-21")]
    Joint6_1_21,
}

/// Command-line arguments.
#[derive(Debug, Parser)]
#[command(
    name = "fdid-design",
    version,
    about = "Design the unknown-input observer gains of a model (Liu 2017 LMIs) and write a \
             gains file for the daemon"
)]
struct Args {
    /// The model file (TOML; format in estimation/MODELS.md).
    #[arg(long, value_name = "FILE")]
    model: PathBuf,
    /// Fixed attenuation level γ (> 0): a feasibility problem.
    #[arg(long, value_name = "G", conflicts_with = "minimize_gamma")]
    gamma: Option<f64>,
    /// Minimise γ (the default when --gamma is not given).
    #[arg(long)]
    minimize_gamma: bool,
    /// Minimum decay rate α ≥ 0 [1/s]: every eigenvalue of R_i has Re λ < −α.
    #[arg(long, value_name = "A")]
    decay_rate: Option<f64>,
    /// Disk pole region |s − C| < R for every R_i [1/s], e.g. --disk=-60,50.
    #[arg(long, value_name = "C,R", allow_hyphen_values = true, value_parser = parse_disk)]
    disk: Option<Disk>,
    /// Use the general H of (4-12) with N free (otherwise H = H* of (3-12)).
    #[arg(long)]
    free_n: bool,
    /// The daemon's sample time Ts [s] for the exact discretisation.
    #[arg(long, value_name = "SECONDS", default_value_t = 0.01)]
    ts: f64,
    /// Margin of the strict LMIs (F ⪯ −margin·I, P ⪰ margin·I).
    #[arg(long, value_name = "M", default_value_t = 1e-6)]
    margin: f64,
    /// ε > 0 of (3-29)/(3-42).
    #[arg(long, value_name = "E", default_value_t = 50.0)]
    epsilon: f64,
    /// Do not scale the states before solving.
    #[arg(long)]
    no_scale: bool,
    /// Solve every T-S rule's LMI, even where rules' LMI data coincide (by default such rules
    /// share one LMI, which is verified for each of them).
    #[arg(long)]
    no_merge_rules: bool,
    /// Accept modes faster than the Nyquist frequency π/Ts (only ρ(Φ_i) < 1 is required).
    #[arg(long)]
    allow_unresolved: bool,
    /// The LMI: `auto` (from the model's class) or `joint-6-1-21` (theorem 6.1.1, K = 0).
    #[arg(long, value_enum, default_value_t = MethodArg::Auto)]
    method: MethodArg,
    /// β > 1 of theorem 6.1.1: (6-1-22) asks Re λ(R) < −β·θ_l, θ_l = −min Re λ(A)
    /// (--method joint-6-1-21; the thesis suggests 2 to 5).
    #[arg(long, value_name = "B", default_value_t = 2.0)]
    beta: f64,
    /// γ₁ of (6-1-21), the attenuation of the decoupled d_1; --gamma G (or the minimised
    /// factor) multiplies γ₁ and γ₂ (--method joint-6-1-21).
    #[arg(long, value_name = "G1", default_value_t = 10.0)]
    gamma1: f64,
    /// γ₂ of (6-1-21), the attenuation of d_2 (--method joint-6-1-21).
    #[arg(long, value_name = "G2", default_value_t = 20.0)]
    gamma2: f64,
    /// Design for the Brownian term K·W instead of the model's W (K in (0, 1]; the gains
    /// file records it, and its model hash stays the model's). For plants whose W makes the
    /// LMI unsolvable (thesis section 7.4: see examples/README.md).
    #[arg(long, value_name = "K", default_value_t = 1.0)]
    noise_scale: f64,
    /// Where to write the gains file.
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
}

fn parse_disk(text: &str) -> Result<Disk, String> {
    let (c, r) = text
        .split_once(',')
        .ok_or_else(|| format!("{text:?}: expected C,R (centre, radius), e.g. -60,50"))?;
    let centre: f64 = c
        .trim()
        .parse()
        .map_err(|e| format!("disk centre {c:?}: {e}"))?;
    let radius: f64 = r
        .trim()
        .parse()
        .map_err(|e| format!("disk radius {r:?}: {e}"))?;
    if !centre.is_finite() || !radius.is_finite() || radius <= 0.0 {
        return Err(format!(
            "disk centre {centre} and radius {radius}: need finite values and radius > 0"
        ));
    }
    Ok(Disk { centre, radius })
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {}", error_chain(&err));
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes, one per line, leaving out a cause whose text the previous line
/// already contains (some library errors print their source in their own message).
fn error_chain(err: &anyhow::Error) -> String {
    let mut lines: Vec<String> = Vec::new();
    for cause in err.chain() {
        let text = cause.to_string();
        if lines.last().is_some_and(|last| last.contains(&text)) {
            continue;
        }
        lines.push(text);
    }
    lines.join("\n  caused by: ")
}

fn options(args: &Args) -> Result<DesignOptions> {
    let gamma = match (args.gamma, args.minimize_gamma) {
        (Some(g), _) if !(g.is_finite() && g > 0.0) => bail!("--gamma {g}: need γ > 0"),
        (Some(g), _) => Gamma::Fixed(g),
        (None, _) => Gamma::Minimize,
    };
    if let Some(a) = args.decay_rate {
        if !(a.is_finite() && a >= 0.0) {
            bail!("--decay-rate {a}: need α ≥ 0");
        }
    }
    if !(args.ts.is_finite() && args.ts > 0.0) {
        bail!("--ts {}: need a positive sample time in seconds", args.ts);
    }
    if !(args.beta.is_finite() && args.beta > 1.0) {
        bail!("--beta {}: need β > 1", args.beta);
    }
    for (name, g) in [("--gamma1", args.gamma1), ("--gamma2", args.gamma2)] {
        if !(g.is_finite() && g > 0.0) {
            bail!("{name} {g}: need a positive attenuation level");
        }
    }
    if !(args.noise_scale.is_finite() && args.noise_scale > 0.0 && args.noise_scale <= 1.0) {
        bail!("--noise-scale {}: need 0 < K ≤ 1", args.noise_scale);
    }
    Ok(DesignOptions {
        gamma,
        decay_rate: args.decay_rate,
        disk: args.disk,
        margin: args.margin,
        free_n: args.free_n,
        scale: !args.no_scale,
        merge_rules: !args.no_merge_rules,
        extra: ClassParams {
            epsilon: args.epsilon,
            gamma1: args.gamma1,
            gamma2: args.gamma2,
            ..ClassParams::default()
        },
    })
}

fn run(args: &Args) -> Result<()> {
    let started = Instant::now();
    let options = options(args)?;
    let model = Model::load(&args.model)
        .with_context(|| format!("bad model file {}", args.model.display()))?;
    let hash = model_hash(&model);
    println!("model: {}", model.origin);
    if let Some(name) = &model.name {
        println!("  name: {name}");
    }
    println!(
        "  class {}, n = {}, m = {}, p = {}, l_f = {}, l_d1 = {}, l_d2 = {}, l_dw = {}, {} \
         rule(s); n̄ = {}",
        model.class_name(),
        model.n(),
        model.m(),
        model.p(),
        model.l_f(),
        model.l_d1(),
        model.l_d2(),
        model.l_dw(),
        model.rules.len(),
        model.n() + 2 * model.l_f()
    );
    println!("  hash {hash}");

    println!("\nexistence analysis:");
    let existence = lmis::existence(&model)
        .with_context(|| format!("existence analysis of {}", model.origin))?;
    for condition in &existence.conditions {
        println!("  {condition}");
    }
    if existence.any_failed() {
        let failed: Vec<String> = existence
            .failures()
            .map(|c| match c.rule {
                Some(r) => format!("{} (rule {})", c.id.label(), r + 1),
                None => c.id.label().to_owned(),
            })
            .collect();
        bail!(
            "{}: the observer does not exist: {} failed",
            model.origin,
            failed.join(", ")
        );
    }
    if existence
        .conditions
        .iter()
        .any(|c| c.verdict != Verdict::Pass)
    {
        println!("  (some conditions were not decided; see above)");
    }

    println!("\nsolving:");
    println!("  {}", describe_options(&options));
    let design = match args.method {
        MethodArg::Auto if args.noise_scale != 1.0 => {
            bail!("--noise-scale is for --method joint-6-1-21")
        }
        MethodArg::Auto => lmis::design(&model, &options),
        MethodArg::Joint6_1_21 => {
            let mut scaled = model.clone();
            for rule in &mut scaled.rules {
                let Some(w) = rule.w.as_mut() else {
                    bail!(
                        "{}: --method joint-6-1-21 needs a stochastic model (W)",
                        model.origin
                    );
                };
                *w *= args.noise_scale;
            }
            let k = nalgebra::DMatrix::zeros(model.m(), model.n());
            println!(
                "  (6-1-21)+(6-1-22) with K = 0, β = {}, γ₁⁰ = {}, γ₂⁰ = {}, W × {}",
                args.beta, args.gamma1, args.gamma2, args.noise_scale
            );
            lmis::design_6_1_21(&scaled, &k, args.beta, &options)
        }
    }
    .with_context(|| format!("observer design for {}", model.origin))?;
    print_design(&design);

    println!(
        "\ndiscretisation at Ts = {} s (zero-order hold, Φ_i = e^(R_i·Ts)):",
        args.ts
    );
    let report = discrete::discretise(&design.gains, args.ts)
        .context("exact discretisation of the observer")?;
    for (i, rule) in report.rules.iter().enumerate() {
        println!(
            "  rule {}: ρ(Φ) = {:.6}  (explicit Euler would give ρ(I + Ts·R) = {:.3}); \
             max |λ(R)| = {:.3} rad/s, time constants {} … {}",
            i + 1,
            rule.radius,
            rule.euler_radius,
            rule.max_modulus,
            seconds(rule.time_constants_s.0),
            seconds(rule.time_constants_s.1)
        );
    }
    println!(
        "  largest Ts resolving every mode (π/|λ|max): {}",
        seconds(report.ts_max())
    );
    let phis: Vec<_> = report.rules.iter().map(|r| &r.phi).collect();
    let lyapunov = discrete::lyapunov_margin(&phis, &design.p)
        .context("discrete Lyapunov check of the observer")?;
    println!(
        "  common Lyapunov check with the LMI's P: max_i λ_max(Φ_iᵀPΦ_i − P)/λ_max(P) = \
         {lyapunov:.3e} ({})",
        if lyapunov < 0.0 {
            "< 0: every convex blend of the Φ_i is stable"
        } else {
            "NOT negative"
        }
    );
    if lyapunov >= 0.0 && report.rules.len() > 1 {
        bail!(
            "design refused at Ts = {} s: the blended T-S observer is not certified stable \
             (max_i λ_max(Φ_iᵀPΦ_i − P)/λ_max(P) = {lyapunov:.3e} ≥ 0; largest spectral \
             radius ρ(Φ_i) = {:.6})",
            args.ts,
            report.max_radius()
        );
    }
    let check = SampleCheck {
        nyquist: !args.allow_unresolved,
        ..SampleCheck::default()
    };
    report
        .check(&check)
        .with_context(|| format!("design refused at Ts = {} s", args.ts))?;
    println!("  accepted: every rule's discrete error dynamics are stable at Ts");

    let mut file = GainsFile::new(
        &format!("fdid-design {}", env!("CARGO_PKG_VERSION")),
        &model,
        &design.gains,
        Some(&report),
    );
    file.method = design.method.to_owned();
    file.gamma = design.gamma;
    file.time_constants_s = Some(design.time_constants_s);
    record_options(&mut file, &options, args);
    record_verification(&mut file, &design, &report);
    file.verification
        .insert("discrete_lyapunov_margin".into(), Value::Number(lyapunov));
    let text = file.to_toml_string().context("rendering the gains file")?;
    write_atomically(&args.out, &text)?;
    // Read it back as the daemon will.
    let back = fs::read_to_string(&args.out)
        .with_context(|| format!("reading back {}", args.out.display()))?;
    GainsFile::load_for(&back, &args.out.display().to_string(), &model)
        .context("the written gains file does not load back")?;
    println!(
        "\nwrote {} ({} bytes; model hash {hash}); total time {:.2?}",
        args.out.display(),
        text.len(),
        started.elapsed()
    );
    Ok(())
}

fn describe_options(options: &DesignOptions) -> String {
    let gamma = match options.gamma {
        Gamma::Fixed(g) => format!("γ = {g} (fixed)"),
        Gamma::Minimize => "γ minimised".to_owned(),
    };
    let decay = options.decay_rate.map_or("no decay rate".to_owned(), |a| {
        format!("decay rate α = {a} 1/s")
    });
    let disk = options.disk.map_or("no disk".to_owned(), |d| {
        format!("disk |s − ({})| < {}", d.centre, d.radius)
    });
    format!(
        "{gamma}; {decay}; {disk}; H {}; margin {:e}; ε = {}; {}",
        if options.free_n {
            "of (4-12) with N free"
        } else {
            "= H* (3-12)"
        },
        options.margin,
        options.extra.epsilon,
        if options.scale {
            "state scaling on"
        } else {
            "no scaling"
        }
    )
}

fn print_design(design: &Design) {
    let info = &design.info;
    println!("  LMI {}", design.method);
    println!(
        "  problem: {} unknowns, {} cone rows, PSD blocks of side {:?}",
        info.unknowns, info.rows, info.psd_sides
    );
    println!(
        "  clarabel: {} after {} iterations; primal {:.6e}, dual {:.6e}; residuals \
         {:.1e}/{:.1e}",
        info.status_label(),
        info.iterations,
        info.primal_objective,
        info.dual_objective,
        info.primal_residual,
        info.dual_residual
    );
    println!(
        "  solve time: build {:.2?}, clarabel {:.2?}, verify {:.2?}, total {:.2?}",
        info.build_time, info.solve_time, info.verify_time, info.wall_time
    );
    match (design.gamma, design.gamma_min) {
        (Some(g), Some(min)) => println!(
            "  minimum γ found {min:.6}; certified γ = {g:.6} (the design is solved at 1.01·γ_min)"
        ),
        (Some(g), None) => println!("  achieved γ = {g:.6}"),
        (None, _) => println!("  no attenuation level (no disturbance channel)"),
    }
    if let Some(low) = design.gamma_infeasible {
        println!(
            "  γ = {low:.6} is infeasible (clarabel's certificate): the optimum lies above it"
        );
    }
    let v = &design.verification;
    println!(
        "  verification ({}): λ_min(P) = {:.3e}; worst LMI eigenvalue {:.3e}",
        if v.passed { "passed" } else { "FAILED" },
        v.p_min_eigenvalue,
        v.worst_lmi_eigenvalue()
    );
    for lmi in &v.lmis {
        println!(
            "    [{}] {} ({}×{}): worst eigenvalue {:.3e} (unscaled {:.3e})",
            if lmi.passed { "pass" } else { "FAIL" },
            lmi.name,
            lmi.dim,
            lmi.dim,
            lmi.worst,
            lmi.worst_unscaled
        );
    }
    for (i, (max_re, eigs)) in v.max_re_r.iter().zip(&v.r_eigenvalues).enumerate() {
        let shown: Vec<String> = eigs
            .iter()
            .map(|&(re, im)| {
                if im == 0.0 {
                    format!("{re:.3}")
                } else {
                    format!("{re:.3}{:+.3}j", im)
                }
            })
            .collect();
        println!(
            "    rule {}: max Re λ(R) = {max_re:.4} 1/s; λ(R) = {}",
            i + 1,
            shown.join(", ")
        );
    }
    for failure in &v.failures {
        println!("    failure: {failure}");
    }
    let (slow, fast) = design.time_constants_s;
    println!(
        "  error time constants: slowest {}, fastest {}",
        seconds(slow),
        seconds(fast)
    );
}

fn seconds(s: f64) -> String {
    if s.is_infinite() {
        "∞ (no decay)".to_owned()
    } else if s >= 1.0 {
        format!("{s:.3} s")
    } else {
        format!("{:.3} ms", s * 1e3)
    }
}

fn record_options(file: &mut GainsFile, options: &DesignOptions, args: &Args) {
    let o = &mut file.options;
    match options.gamma {
        Gamma::Fixed(g) => {
            o.insert("gamma".into(), Value::Text("fixed".into()));
            o.insert("gamma_fixed".into(), Value::Number(g));
        }
        Gamma::Minimize => {
            o.insert("gamma".into(), Value::Text("minimize".into()));
        }
    }
    if let Some(a) = options.decay_rate {
        o.insert("decay_rate".into(), Value::Number(a));
    }
    if let Some(d) = options.disk {
        o.insert("disk".into(), Value::Numbers(vec![d.centre, d.radius]));
    }
    o.insert("margin".into(), Value::Number(options.margin));
    o.insert("free_n".into(), Value::Bool(options.free_n));
    o.insert("scale".into(), Value::Bool(options.scale));
    o.insert("merge_rules".into(), Value::Bool(options.merge_rules));
    o.insert("epsilon".into(), Value::Number(options.extra.epsilon));
    if let Some(theta) = options.extra.theta {
        o.insert("theta".into(), Value::Number(theta));
    }
    if args.method == MethodArg::Joint6_1_21 {
        o.insert("method".into(), Value::Text("joint-6-1-21".into()));
        o.insert("state_feedback".into(), Value::Text("K = 0".into()));
        o.insert("beta".into(), Value::Number(args.beta));
        o.insert("gamma1".into(), Value::Number(args.gamma1));
        o.insert("gamma2".into(), Value::Number(args.gamma2));
        o.insert("noise_scale".into(), Value::Number(args.noise_scale));
    }
    o.insert("ts".into(), Value::Number(args.ts));
    o.insert("nyquist_check".into(), Value::Bool(!args.allow_unresolved));
}

fn record_verification(file: &mut GainsFile, design: &Design, report: &discrete::DiscreteReport) {
    let v = &design.verification;
    let o = &mut file.verification;
    o.insert("passed".into(), Value::Bool(v.passed));
    o.insert("p_min_eigenvalue".into(), Value::Number(v.p_min_eigenvalue));
    o.insert(
        "worst_lmi_eigenvalue".into(),
        Value::Number(v.worst_lmi_eigenvalue()),
    );
    o.insert("max_re_r".into(), Value::Numbers(v.max_re_r.clone()));
    for lmi in &v.lmis {
        o.insert(
            format!("lmi {}: worst eigenvalue [scaled, unscaled]", lmi.name),
            Value::Numbers(vec![lmi.worst, lmi.worst_unscaled]),
        );
    }
    if let Some(low) = design.gamma_infeasible {
        o.insert("gamma_infeasible".into(), Value::Number(low));
    }
    if let Some(min) = design.gamma_min {
        o.insert("gamma_min".into(), Value::Number(min));
    }
    o.insert(
        "solver_status".into(),
        Value::Text(design.info.status_label()),
    );
    o.insert(
        "solver_iterations".into(),
        Value::Number(f64::from(design.info.iterations)),
    );
    o.insert(
        "max_spectral_radius".into(),
        Value::Number(report.max_radius()),
    );
}

/// Writes `text` to `path` atomically: a new temporary file beside it, flushed and synced,
/// then renamed over `path` (a reader sees the old file or the new one, never a partial one).
fn write_atomically(path: &Path, text: &str) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .with_context(|| format!("--out {}: not a file name", path.display()))?;
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| -> Result<()> {
        let mut f = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
            .with_context(|| format!("creating {}", tmp.display()))?;
        f.write_all(text.as_bytes())
            .with_context(|| format!("writing {}", tmp.display()))?;
        f.sync_all()
            .with_context(|| format!("syncing {}", tmp.display()))?;
        fs::rename(&tmp, path)
            .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
        Ok(())
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}
