//! Bench of the T-S observer design (LMI (4-13), [`design_4_13`]) against the same LMIs solved
//! through CVXPY + Clarabel in Python (`design/bench/cvxpy_4_13.py`).
//!
//! ```text
//! cargo bench -p fdid-design --bench ts_design -- [model.toml] [--runs N] [--h-star]
//!     [--decay-rate A] [--gamma G] [--margin M] [--python-runs N] [--no-python] [--no-unscaled]
//!     [--export-only out.json]
//! ```
//!
//! (`design/bench/run.sh [model.toml]` creates the Python venv and runs this.) Without a model,
//! `examples/turbine-ts-model.toml` is used when it exists, otherwise a synthetic 24-rule model
//! of the size of DESIGN.md §8's anchor (`n̄ = 10`, `p = 4`, 24 LMIs of side 20).
//!
//! For each of "γ given" (1.25·γ_min unless `--gamma`) and "γ minimised" it times
//! [`design_4_13`] (median of `--runs`), writes the data the LMI is built from (augmented
//! matrices, `T`, `H`, `F`, `G`, `B̄_M Q`, the state scaling, the margins) to a JSON file, runs
//! the Python script on that file (scaled as ours, and unscaled), and prints a table.
//!
//! Same data: Python reads the numbers this bench computed with the crate's own
//! `Augmented`/`DecouplingBasis`/`FixedGains`/`state_scaling` (the steps of `solve_once`
//! in `design/src/lmis/observer.rs`); nothing is re-derived from the TOML.

#![allow(missing_docs, clippy::print_stdout)]

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::time::{Duration, Instant};

use estimation::augmented::Augmented;
use estimation::gains::{DecouplingBasis, FixedGains};
use estimation::linalg::DEFAULT_RANK_TOLERANCE;
use estimation::model::Model;
use fdid_design::lmis::{
    Design, DesignOptions, Gamma, design_4_13, projector_range, state_scaling,
};
use fdid_design::sdp::SolveSettings;
use nalgebra::DMatrix;
use serde_json::{Value, json};

const THIS_DIR: &str = env!("CARGO_MANIFEST_DIR");

struct Args {
    model: Option<PathBuf>,
    runs: usize,
    python_runs: usize,
    /// `None`: both `H = H*` and `N` free.
    free_n: Option<bool>,
    decay_rate: Option<f64>,
    gamma: Option<f64>,
    margin: f64,
    python: bool,
    unscaled: bool,
    /// Also time the design with every rule's LMI solved (`merge_rules: false`).
    every_rule: bool,
    export_only: Option<PathBuf>,
}

fn parse_args() -> Result<Args, String> {
    let mut a = Args {
        model: None,
        runs: 3,
        python_runs: 1,
        free_n: None,
        decay_rate: None,
        gamma: None,
        margin: DesignOptions::default().margin,
        python: true,
        unscaled: true,
        every_rule: true,
        export_only: None,
    };
    let mut it = std::env::args().skip(1);
    let num = |name: &str, v: Option<String>| -> Result<f64, String> {
        v.ok_or_else(|| format!("{name} needs a value"))?
            .parse::<f64>()
            .map_err(|e| format!("{name}: {e}"))
    };
    while let Some(arg) = it.next() {
        match arg.as_str() {
            // cargo bench passes `--bench` to every bench binary.
            "--bench" => {}
            "--runs" => a.runs = num("--runs", it.next())?.max(1.0) as usize,
            "--python-runs" => a.python_runs = num("--python-runs", it.next())?.max(1.0) as usize,
            "--h-star" => a.free_n = Some(false),
            "--free-n" => a.free_n = Some(true),
            "--decay-rate" => a.decay_rate = Some(num("--decay-rate", it.next())?),
            "--gamma" => a.gamma = Some(num("--gamma", it.next())?),
            "--margin" => a.margin = num("--margin", it.next())?,
            "--no-python" => a.python = false,
            "--no-unscaled" => a.unscaled = false,
            "--no-every-rule" => a.every_rule = false,
            "--export-only" => {
                a.export_only = Some(PathBuf::from(
                    it.next().ok_or("--export-only needs a path")?,
                ));
            }
            s if s.starts_with("--") => return Err(format!("unknown option {s}")),
            s => a.model = Some(PathBuf::from(s)),
        }
    }
    Ok(a)
}

fn mat(m: &DMatrix<f64>) -> Value {
    Value::Array(
        m.row_iter()
            .map(|r| Value::Array(r.iter().map(|v| json!(v)).collect()))
            .collect(),
    )
}

/// The data of (4-13) exactly as `solve_once` forms it, as JSON.
fn export(model: &Model, label: &str, options: &DesignOptions) -> Result<Value, String> {
    let aug = Augmented::new(model).map_err(|e| e.to_string())?;
    let basis = DecouplingBasis::of(&aug, DEFAULT_RANK_TOLERANCE).map_err(|e| e.to_string())?;
    let fixed = FixedGains::new(&aug, basis.h_particular()).map_err(|e| e.to_string())?;
    let nb = aug.n_bar();
    let d_d = if aug.output_blended {
        DMatrix::identity(aug.p, aug.p)
    } else {
        aug.d_d.clone()
    };
    let scale = if options.scale {
        state_scaling(&fixed).map(|t| t.iter().copied().collect::<Vec<_>>())
    } else {
        None
    };
    let settings = SolveSettings::default();
    Ok(json!({
        "model": label,
        "lmi": "(4-13)",
        "n_bar": nb,
        "p": aug.p,
        "rules": aug.rules.len(),
        "c_bar": mat(&aug.c_bar),
        "d_d": mat(&d_d),
        "t_mat": mat(&fixed.t),
        "h_mat": mat(&fixed.h),
        "f": mat(&basis.f),
        // `Uᵀ` with `G = UUᵀ`: `Z = PN'` is `n̄×r` (see `projector_range`).
        "g": mat(&projector_range(&basis.g).transpose()),
        "h_particular": mat(&basis.h_particular()),
        "a_bar": aug.rules.iter().map(|r| mat(&r.a_bar)).collect::<Vec<_>>(),
        "b_d2_bar": aug.rules.iter().map(|r| mat(&r.b_d2_bar)).collect::<Vec<_>>(),
        "scale": scale,
        "free_n": options.free_n,
        "decay_rate": options.decay_rate,
        "margin": options.margin,
        "margin_backoff": settings.margin_backoff,
        "verify_margin_rel": settings.verify.margin_rel,
        "clarabel": {
            "max_iter": settings.max_iter,
            "tol_gap_abs": settings.tol_gap_abs,
            "tol_gap_rel": settings.tol_gap_rel,
            "tol_feas": settings.tol_feas,
        },
    }))
}

/// A tiny deterministic generator (no `rand` dependency): uniform in [-1, 1).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((self.0 >> 11) as f64 / (1_u64 << 53) as f64).mul_add(2.0, -1.0)
    }
}

fn toml_matrix(m: &DMatrix<f64>) -> String {
    let rows: Vec<String> = m
        .row_iter()
        .map(|r| {
            let v: Vec<String> = r.iter().map(|x| format!("{x:e}")).collect();
            format!("[{}]", v.join(", "))
        })
        .collect();
    format!("[{}]", rows.join(", "))
}

/// A synthetic 24-rule T-S model of the anchor's size: `n = 6`, `m = 2`, `p = 4`, one actuator
/// and one sensor fault (`n̄ = 10`), one decoupled and two attenuated disturbances, `D_d` 4×4:
/// 24 LMIs of side `10 + 2 + 4 + 4 = 20` sharing one 10×10 `P`. The states are badly scaled
/// (a similarity `diag(1e-3 … 1e3)` of a well-scaled system), like the turbine's.
fn synthetic_model() -> String {
    let (n, m, p) = (6, 2, 4);
    let mut rng = Lcg(0x05ee_d413);
    let s: Vec<f64> = [1e-3, 1e-2, 1e-1, 1e1, 1e2, 1e3].to_vec();
    let mut base = DMatrix::from_fn(n, n, |_, _| 0.6 * rng.next());
    for i in 0..n {
        base[(i, i)] -= 3.0 + i as f64;
    }
    let d1 = DMatrix::from_fn(n, n, |_, _| 0.8 * rng.next());
    let d2 = DMatrix::from_fn(n, n, |_, _| 0.5 * rng.next());
    let b0 = DMatrix::from_fn(n, m, |_, _| rng.next());
    let c0 = DMatrix::from_fn(p, n, |i, j| if i == j { 1.0 } else { 0.2 * rng.next() });
    let bd1 = DMatrix::from_fn(n, 1, |_, _| 0.2 * rng.next());
    let bd2 = DMatrix::from_fn(n, 2, |_, _| 0.1 * rng.next());
    let dd = DMatrix::from_fn(p, p, |i, j| if i == j { 0.05 } else { 0.01 * rng.next() });
    // x = S x̃: A = S Ã S⁻¹, B = S B̃, C = C̃ S⁻¹.
    let a_of = |x: &DMatrix<f64>| DMatrix::from_fn(n, n, |i, j| x[(i, j)] * s[i] / s[j]);
    let rows = |x: &DMatrix<f64>| DMatrix::from_fn(x.nrows(), x.ncols(), |i, j| x[(i, j)] * s[i]);
    let c = DMatrix::from_fn(p, n, |i, j| c0[(i, j)] / s[j]);
    let mut out = String::from("name = \"synthetic 24-rule T-S model (bench)\"\n\n[system]\n");
    out += &format!("C = {}\n\n", toml_matrix(&c));
    out += "[[fault]]\nname = \"actuator 1\"\nkind = \"actuator\"\ninput = 1\n\n";
    out += "[[fault]]\nname = \"sensor 1\"\nkind = \"sensor\"\noutput = 1\n\n";
    out += &format!(
        "[unknown_inputs]\nB_d1 = {}\nB_d2 = {}\nD_d = {}\n\n",
        toml_matrix(&rows(&bd1)),
        toml_matrix(&rows(&bd2)),
        toml_matrix(&dd)
    );
    out += "[nonlinearity]\nclass = \"ts_fuzzy\"\n\n[ts_fuzzy]\nmembership = \"triangular\"\n\n";
    let g1 = [-1.0, -1.0 / 3.0, 1.0 / 3.0, 1.0];
    let g2 = [-1.0, -0.6, -0.2, 0.2, 0.6, 1.0];
    out += "[[ts_fuzzy.premise]]\nname = \"v\"\ngrid = [-1.0, -0.3333333333333333, 0.3333333333333333, 1.0]\n\n";
    out += "[[ts_fuzzy.premise]]\nname = \"w\"\ngrid = [-1.0, -0.6, -0.2, 0.2, 0.6, 1.0]\n\n";
    for (k1, v) in g1.iter().enumerate() {
        for (k2, w) in g2.iter().enumerate() {
            let a = &base + &d1 * *v + &d2 * (*w * *v);
            let b = &b0 * (1.0 + 0.3 * *w);
            out += &format!(
                "[[ts_fuzzy.rule]]\nname = \"rule {k1}-{k2}\"\nA = {}\nB = {}\n\n",
                toml_matrix(&a_of(&a)),
                toml_matrix(&rows(&b))
            );
        }
    }
    out
}

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v.get(v.len() / 2).copied().unwrap_or_default()
}

struct Row {
    tool: String,
    config: &'static str,
    mode: &'static str,
    gamma: Option<f64>,
    status: String,
    verified: bool,
    worst: Option<f64>,
    wall: Option<Duration>,
    note: String,
}

/// Times `runs` designs; the result of the last one and the median wall time.
fn time_ours(
    model: &Model,
    options: &DesignOptions,
    runs: usize,
) -> (Result<Design, String>, Duration) {
    let mut times = Vec::with_capacity(runs);
    let mut last = Err("not run".to_owned());
    for _ in 0..runs {
        let t0 = Instant::now();
        last = design_4_13(model, options).map_err(|e| e.to_string());
        times.push(t0.elapsed());
    }
    (last, median(times))
}

fn ours_row(
    config: &'static str,
    mode: &'static str,
    res: &Result<Design, String>,
    wall: Duration,
    options: &DesignOptions,
) -> Row {
    let tool = format!(
        "fdid-design ({}{})",
        if options.scale { "scaled" } else { "unscaled" },
        if options.merge_rules {
            ""
        } else {
            ", every rule"
        }
    );
    match res {
        Ok(d) => Row {
            tool,
            config,
            mode,
            gamma: if mode == "γ minimised" {
                d.gamma_min
            } else {
                d.gamma
            },
            status: d.info.status_label(),
            verified: d.verification.passed,
            worst: Some(d.verification.worst_lmi_eigenvalue()),
            wall: Some(wall),
            note: format!(
                "{} it (final solve), clarabel {:.0?}",
                d.info.iterations, d.info.solve_time
            ),
        },
        Err(e) => Row {
            tool,
            config,
            mode,
            gamma: None,
            status: "error".into(),
            verified: false,
            worst: None,
            wall: Some(wall),
            note: e.chars().take(120).collect(),
        },
    }
}

fn venv_python() -> PathBuf {
    Path::new(THIS_DIR).join("bench/.venv/bin/python")
}

fn python_row(
    config: &'static str,
    data: &Path,
    mode: &'static str,
    gamma: Option<f64>,
    scaled: bool,
    runs: usize,
) -> Row {
    let script = Path::new(THIS_DIR).join("bench/cvxpy_4_13.py");
    let mut cmd = Command::new(venv_python());
    cmd.arg(&script).arg("--data").arg(data);
    cmd.arg("--repeat").arg(runs.to_string());
    match gamma {
        Some(g) => cmd.arg("--gamma").arg(format!("{g:e}")),
        None => cmd.arg("--minimize-gamma"),
    };
    if !scaled {
        cmd.arg("--no-scale");
    }
    let tool = format!(
        "CVXPY+Clarabel{}",
        if scaled { " (scaled)" } else { " (unscaled)" }
    );
    let fail = |note: String| Row {
        tool: tool.clone(),
        config,
        mode,
        gamma: None,
        status: "error".into(),
        verified: false,
        worst: None,
        wall: None,
        note,
    };
    let out = match cmd.output() {
        Ok(o) => o,
        Err(e) => return fail(format!("cannot run {}: {e}", venv_python().display())),
    };
    let stdout = String::from_utf8_lossy(&out.stdout);
    let Some(line) = stdout
        .lines()
        .rev()
        .find(|l| l.trim_start().starts_with('{'))
    else {
        let err = String::from_utf8_lossy(&out.stderr);
        return fail(format!("no JSON from the script: {}", err.trim()));
    };
    let v: Value = match serde_json::from_str(line) {
        Ok(v) => v,
        Err(e) => return fail(format!("bad JSON: {e}")),
    };
    let f = |k: &str| v.get(k).and_then(Value::as_f64);
    let s = |k: &str| v.get(k).and_then(Value::as_str).unwrap_or("").to_owned();
    Row {
        tool,
        config,
        mode,
        gamma: f("gamma"),
        status: s("status"),
        verified: v.get("verified").and_then(Value::as_bool).unwrap_or(false),
        worst: f("worst_eigenvalue"),
        wall: f("wall_s").map(Duration::from_secs_f64),
        note: format!(
            "build {:.3} s, compile {:.3} s, solve {:.3} s{}",
            f("build_s").unwrap_or(f64::NAN),
            f("compile_s").unwrap_or(f64::NAN),
            f("solve_s").unwrap_or(f64::NAN),
            match s("failure").as_str() {
                "" => String::new(),
                x => format!("; {x}"),
            }
        ),
    }
}

fn print_table(rows: &[Row]) {
    println!(
        "{:<7} {:<34} {:<12} {:>9} {:<20} {:>8} {:>11} {:>9} {:>6}  notes",
        "H", "tool", "mode", "γ", "status", "verified", "worst eig", "wall", "ratio"
    );
    println!("{}", "-".repeat(148));
    let mut configs: Vec<&str> = rows.iter().map(|r| r.config).collect();
    configs.dedup();
    for config in configs {
        for mode in ["γ given", "γ minimised"] {
            let ours = rows
                .iter()
                .find(|r| r.config == config && r.mode == mode && r.tool == "fdid-design (scaled)")
                .and_then(|r| r.wall);
            for r in rows.iter().filter(|r| r.config == config && r.mode == mode) {
                let ratio = match (r.wall, ours) {
                    (Some(w), Some(o)) if o.as_secs_f64() > 0.0 => {
                        format!("{:.2}", w.as_secs_f64() / o.as_secs_f64())
                    }
                    _ => "-".into(),
                };
                println!(
                    "{:<7} {:<34} {:<12} {:>9} {:<20} {:>8} {:>11} {:>9} {:>6}  {}",
                    r.config,
                    r.tool,
                    r.mode,
                    r.gamma.map_or("-".into(), |g| format!("{g:.4}")),
                    r.status,
                    if r.verified { "yes" } else { "NO" },
                    r.worst.map_or("-".into(), |w| format!("{w:.3e}")),
                    r.wall
                        .map_or("-".into(), |w| format!("{:.3} s", w.as_secs_f64())),
                    ratio,
                    r.note
                );
            }
        }
    }
    println!(
        "ratio = wall time / wall time of fdid-design (scaled), same H and mode (> 1: ours is \
         faster)"
    );
}

fn load_model(args: &Args) -> Result<(Model, String), String> {
    let workspace = Path::new(THIS_DIR).join("..");
    let default_turbine = workspace.join("examples/turbine-ts-model.toml");
    let resolve = |p: &Path| {
        if p.is_absolute() || p.exists() {
            p.to_path_buf()
        } else {
            workspace.join(p)
        }
    };
    let synthetic = args.model.as_deref() == Some(Path::new("synthetic"));
    let path = if synthetic {
        None
    } else {
        args.model
            .as_deref()
            .map(resolve)
            .or_else(|| default_turbine.exists().then_some(default_turbine))
    };
    match path {
        Some(path) => {
            let m = Model::load(&path).map_err(|e| e.to_string())?;
            let label = path.canonicalize().unwrap_or(path).display().to_string();
            Ok((m, label))
        }
        None => Model::from_toml_str(&synthetic_model(), "synthetic")
            .map(|m| {
                (
                    m,
                    "synthetic 24-rule model (n̄ = 10, p = 4, LMIs 20×20)".to_owned(),
                )
            })
            .map_err(|e| format!("synthetic model: {e}")),
    }
}

fn config_name(free_n: bool) -> &'static str {
    if free_n { "N free" } else { "H = H*" }
}

fn main() -> ExitCode {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("ts_design: {e}");
            return ExitCode::FAILURE;
        }
    };
    let (model, label) = match load_model(&args) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("ts_design: {e}");
            return ExitCode::FAILURE;
        }
    };
    let base = DesignOptions {
        decay_rate: args.decay_rate,
        margin: args.margin,
        ..DesignOptions::default()
    };
    if let Some(path) = &args.export_only {
        let opts = DesignOptions {
            free_n: args.free_n.unwrap_or(false),
            ..base
        };
        let written = export(&model, &label, &opts).and_then(|d| {
            std::fs::write(path, d.to_string()).map_err(|e| format!("{}: {e}", path.display()))
        });
        return match written {
            Ok(()) => {
                println!("wrote {}", path.display());
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("ts_design: {e}");
                ExitCode::FAILURE
            }
        };
    }
    let configs: Vec<bool> = match args.free_n {
        Some(f) => vec![f],
        None => vec![false, true],
    };
    let python = args.python && venv_python().exists();
    let aug_sizes = Augmented::new(&model)
        .map(|a| (a.rules.len(), a.n_bar(), a.p))
        .unwrap_or_default();
    println!("T-S observer design (4-13): {label}");
    println!(
        "  {} rules, n̄ = {}, p = {}; margin {:e} (on the scaled matrix when scaled; imposed ×{}, \
         verified ×{}); decay rate {}; fdid-design: median of {} runs",
        aug_sizes.0,
        aug_sizes.1,
        aug_sizes.2,
        base.margin,
        1.0 + SolveSettings::default().margin_backoff,
        1.0 - SolveSettings::default().verify.margin_rel,
        base.decay_rate
            .map_or("none".to_owned(), |a| format!("α = {a}")),
        args.runs
    );
    if args.python && !python {
        println!(
            "  The Python venv {} is missing: run `bash design/bench/run.sh` (it creates it) to \
             compare with CVXPY+Clarabel. Our figures only.",
            venv_python().display()
        );
    }

    let mut rows = Vec::new();
    let mut gamma_given = args.gamma;
    for free_n in configs {
        let config = config_name(free_n);
        let opts = DesignOptions { free_n, ..base };
        let data_path =
            std::env::temp_dir().join(format!("ts_design_{}_{free_n}.json", std::process::id()));
        let exported = export(&model, &label, &opts).and_then(|d| {
            std::fs::write(&data_path, d.to_string())
                .map_err(|e| format!("{}: {e}", data_path.display()))
        });
        if let Err(e) = &exported {
            eprintln!("ts_design: {config}: cannot export the data: {e}");
        }
        // γ minimised first: it sets the given γ (1.25·γ_min of the first configuration).
        let min_opts = DesignOptions {
            gamma: Gamma::Minimize,
            ..opts
        };
        let (min_res, min_wall) = time_ours(&model, &min_opts, args.runs);
        if gamma_given.is_none() {
            gamma_given = min_res
                .as_ref()
                .ok()
                .and_then(|d| d.gamma_min)
                .map(|g| 1.25 * g);
        }
        let Some(g_given) = gamma_given else {
            eprintln!("ts_design: {config}: γ minimisation failed and no --gamma given");
            continue;
        };
        let fix_opts = DesignOptions {
            gamma: Gamma::Fixed(g_given),
            ..opts
        };
        let (fix_res, fix_wall) = time_ours(&model, &fix_opts, args.runs);
        println!(
            "  {config}: γ given = {g_given:.5}{}",
            if args.gamma.is_some() {
                ""
            } else {
                " (1.25·γ_min of the first configuration)"
            }
        );
        if let Ok(d) = &min_res {
            println!(
                "  {config}: γ minimised → γ_min = {:.5}, certified at {:.5}; error time constants \
                 slowest {:.3} s, fastest {:.3e} s",
                d.gamma_min.unwrap_or(f64::NAN),
                d.gamma.unwrap_or(f64::NAN),
                d.time_constants_s.0,
                d.time_constants_s.1
            );
        }
        rows.push(ours_row(config, "γ given", &fix_res, fix_wall, &fix_opts));
        rows.push(ours_row(
            config,
            "γ minimised",
            &min_res,
            min_wall,
            &min_opts,
        ));
        if args.unscaled {
            let unscaled = DesignOptions {
                scale: false,
                ..min_opts
            };
            let (res, wall) = time_ours(&model, &unscaled, 1);
            rows.push(ours_row(config, "γ minimised", &res, wall, &unscaled));
        }
        if args.every_rule {
            // The same LMIs without merging the rules whose data coincide: clarabel on the
            // same 24 cones as CVXPY's.
            for (mode, o) in [("γ given", &fix_opts), ("γ minimised", &min_opts)] {
                let every = DesignOptions {
                    merge_rules: false,
                    ..*o
                };
                let (res, wall) = time_ours(&model, &every, 1);
                rows.push(ours_row(config, mode, &res, wall, &every));
            }
        }
        if python && exported.is_ok() {
            for (mode, g) in [("γ given", Some(g_given)), ("γ minimised", None)] {
                rows.push(python_row(
                    config,
                    &data_path,
                    mode,
                    g,
                    true,
                    args.python_runs,
                ));
                if args.unscaled {
                    rows.push(python_row(
                        config,
                        &data_path,
                        mode,
                        g,
                        false,
                        args.python_runs,
                    ));
                }
            }
        }
        let _ = std::fs::remove_file(&data_path);
    }
    println!();
    print_table(&rows);
    if python {
        println!(
            "CVXPY wall = build + compile + solve (median of {} run(s)); CVXPY minimises γ² once, \
             fdid-design minimises (early stop), confirms γ_min by a feasibility problem at \
             0.999·γ_min (searching down when that is feasible) and re-solves at 1.01·γ_min.\n\
             fdid-design solves one LMI for rules whose data coincide and verifies every rule; \
             'every rule' rows solve all of them, as CVXPY does.\nworst eig = λ_max over the rules of the LMI matrix rebuilt from the \
             answer (scaled rows: of diag(t,1…)·F·diag(t,1…)), must be ≤ −{:e}; verified also \
             needs P ≻ 0 (same margin) and every R_i Hurwitz",
            args.python_runs,
            base.margin * (1.0 - SolveSettings::default().verify.margin_rel)
        );
    }
    ExitCode::SUCCESS
}
