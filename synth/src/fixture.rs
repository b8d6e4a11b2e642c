//! Recordings shared by the tests (feature `test-fixtures`): a scenario's run is simulated once
//! per build and stored under the build's target folder, then read back by every test binary
//! that needs it, instead of each one simulating the same 4400 s again.
//!
//! A recording is keyed by the scenario as a whole (its `Debug` form: seed, duration, wind,
//! faults … everything the run depends on) and by a fingerprint of the code that makes the
//! output (`build.rs`: this crate's sources and scenarios, the `turbine` crate, `Cargo.lock`,
//! target and profile). The file name carries a hash of both, the file's header the full key,
//! which is compared on reading: a stale or foreign file is never used, it is regenerated.
//!
//! Files go to `<target>/test-fixtures/`, `<target>` being the cargo target folder that holds
//! the running test binary (found by cargo's `CACHEDIR.TAG` or `.rustc_info.json`); if there is
//! none, the run is kept in memory only. A file is written under a temporary name and renamed
//! into place when complete, and a lock file (created exclusively, holding the writer's process
//! id) makes a second process that needs the same recording wait for the first instead of
//! simulating it twice; a lock left by a process that died is taken over. Within one process
//! each recording is read or simulated once ([`samples`] returns the same slice to every
//! caller). Writing a recording removes those of the same scenario name, seed and duration
//! that other builds left, so the folder holds one file per run, not one per change of the
//! simulator.
//!
//! A scenario whose aerodynamics come from a table file is keyed by the table's path, not its
//! contents: [`samples`] refuses it ([`FixtureError::ExternalTable`]).

use std::collections::HashMap;
use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

use crate::record::{Commands, FaultValue, Region, Sample, TruthSignals, TruthState};
use crate::scenario::{AeroSpec, Scenario};
use crate::sensors::SENSOR_COUNT;
use crate::sim::{SimError, Simulation};

/// Fingerprint of the code that makes a run's output (see the module documentation).
pub const OUTPUT_FINGERPRINT: &str = env!("SYNTH_OUTPUT_FINGERPRINT");

/// First bytes of a recording file (the format's version is its last digit).
const MAGIC: &[u8; 8] = b"FDIDREC1";

/// How long a process waits for another one generating the same recording before it
/// simulates the run itself.
const LOCK_WAIT: Duration = Duration::from_secs(600);

/// Why a shared recording could not be produced.
#[derive(Debug, thiserror::Error)]
pub enum FixtureError {
    /// The scenario cannot be simulated.
    #[error("cannot simulate scenario `{scenario}`: {source}")]
    Simulation {
        /// Scenario name.
        scenario: String,
        /// What went wrong (boxed: it is large, and this error is rare).
        #[source]
        source: Box<SimError>,
    },
    /// The scenario reads an aerodynamic table from a file, which the key does not cover.
    #[error("scenario `{0}` reads its aerodynamics from a file: not a shareable recording")]
    ExternalTable(String),
    /// The recording file could not be written or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        #[source]
        source: std::io::Error,
    },
}

/// Every sample of `scenario`'s run, simulated once per build and shared (see the module
/// documentation). The slice lives as long as the process.
///
/// # Errors
///
/// [`FixtureError`] when the scenario cannot be simulated or shared. A recording that cannot be
/// stored (read-only target folder …) is not an error: the run is then kept in memory only.
pub fn samples(scenario: &Scenario) -> Result<&'static [Sample], FixtureError> {
    if matches!(scenario.aero, AeroSpec::Table { .. }) {
        return Err(FixtureError::ExternalTable(scenario.name.clone()));
    }
    let key = key(scenario);
    type Slot = Arc<Mutex<Option<&'static [Sample]>>>;
    let slot = {
        static SLOTS: OnceLock<Mutex<HashMap<String, Slot>>> = OnceLock::new();
        let mut slots = SLOTS
            .get_or_init(Mutex::default)
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        Arc::clone(slots.entry(key.clone()).or_default())
    };
    // Held while the run is read or simulated: a second thread asking for it waits, then finds
    // it (other runs go on meanwhile: one slot per key).
    let mut run = slot
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    if let Some(run) = *run {
        return Ok(run);
    }
    let loaded: &'static [Sample] = Box::leak(load_or_generate(scenario, &key)?.into_boxed_slice());
    *run = Some(loaded);
    Ok(loaded)
}

/// The key of a scenario's run: the output fingerprint and the whole scenario.
#[must_use]
pub fn key(scenario: &Scenario) -> String {
    format!("synth {OUTPUT_FINGERPRINT}\n{scenario:?}")
}

/// File name of the recording of `scenario` under `key`.
fn file_name(scenario: &Scenario, key: &str) -> String {
    let name: String = scenario
        .name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
        .collect();
    format!(
        "{name}-seed{}-{}s-{:016x}.rec",
        scenario.seed,
        scenario.duration_s,
        fnv1a(key.as_bytes())
    )
}

/// The folder recordings go to: `<target>/test-fixtures`, `<target>` the nearest ancestor of
/// the running executable that has cargo's `CACHEDIR.TAG` (written only when cargo creates the
/// folder itself) or its `.rustc_info.json` (written at every build).
#[must_use]
pub fn fixture_dir() -> Option<PathBuf> {
    let exe = std::env::current_exe().ok()?;
    Some(target_folder(&exe)?.join("test-fixtures"))
}

/// The cargo target folder that holds `exe`: its nearest ancestor with cargo's marks.
fn target_folder(exe: &Path) -> Option<&Path> {
    exe.ancestors()
        .skip(1)
        .find(|dir| dir.join("CACHEDIR.TAG").is_file() || dir.join(".rustc_info.json").is_file())
}

fn simulate(scenario: &Scenario) -> Result<Vec<Sample>, FixtureError> {
    Simulation::new(scenario)
        .map(Simulation::collect)
        .map_err(|source| FixtureError::Simulation {
            scenario: scenario.name.clone(),
            source: Box::new(source),
        })
}

fn load_or_generate(scenario: &Scenario, key: &str) -> Result<Vec<Sample>, FixtureError> {
    let Some(dir) = fixture_dir() else {
        return simulate(scenario);
    };
    if std::fs::create_dir_all(&dir).is_err() {
        return simulate(scenario);
    }
    let path = dir.join(file_name(scenario, key));
    let lock_path = path.with_extension("lock");
    let started = Instant::now();
    loop {
        if let Some(run) = read_file(&path, key) {
            return Ok(run);
        }
        match Lock::take(&lock_path) {
            LockAttempt::Taken(lock) => {
                // Another process may have finished between the read and the lock.
                if let Some(run) = read_file(&path, key) {
                    return Ok(run);
                }
                let run = simulate(scenario)?;
                write_file(&path, key, &run)?;
                remove_stale(&dir, &path);
                drop(lock);
                return Ok(run);
            }
            LockAttempt::Held if started.elapsed() < LOCK_WAIT => {
                std::thread::sleep(Duration::from_millis(100));
            }
            LockAttempt::Held | LockAttempt::Unavailable => return simulate(scenario),
        }
    }
}

/// Removes the recordings of the same scenario name, seed and duration made by other builds
/// (another fingerprint or scenario text), so that the folder does not grow with every change
/// of the simulator: only `fresh` stays.
fn remove_stale(dir: &Path, fresh: &Path) {
    let Some(name) = fresh.file_name().and_then(|n| n.to_str()) else {
        return;
    };
    // `<name>-seed<seed>-<duration>s-` followed by the 16-digit hash and `.rec`.
    let Some(prefix) = name.get(..name.len().saturating_sub("0123456789abcdef.rec".len())) else {
        return;
    };
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        let stale = path.file_name().and_then(|n| n.to_str()).is_some_and(|n| {
            n != name && n.starts_with(prefix) && n.ends_with(".rec") && n.len() == name.len()
        });
        if stale {
            std::fs::remove_file(&path).ok();
        }
    }
}

/// An exclusive lock file holding the owner's process id, removed on drop.
struct Lock(PathBuf);

enum LockAttempt {
    Taken(Lock),
    /// A live process holds it.
    Held,
    /// The folder does not allow a lock file.
    Unavailable,
}

impl Lock {
    fn take(path: &Path) -> LockAttempt {
        match File::options().write(true).create_new(true).open(path) {
            Ok(mut file) => {
                if write!(file, "{}", std::process::id()).is_err() {
                    std::fs::remove_file(path).ok();
                    return LockAttempt::Unavailable;
                }
                LockAttempt::Taken(Self(path.to_owned()))
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                let owner = std::fs::read_to_string(path).unwrap_or_default();
                let alive = owner
                    .trim()
                    .parse::<u32>()
                    .is_ok_and(|pid| Path::new(&format!("/proc/{pid}")).exists());
                // An empty file may be one being written this instant: give it a moment.
                let fresh = std::fs::metadata(path)
                    .and_then(|m| m.modified())
                    .is_ok_and(|t| t.elapsed().unwrap_or_default() < Duration::from_secs(2));
                if alive || (owner.is_empty() && fresh) {
                    LockAttempt::Held
                } else {
                    // Left by a process that died: remove it and try again next time round.
                    std::fs::remove_file(path).ok();
                    LockAttempt::Held
                }
            }
            Err(_) => LockAttempt::Unavailable,
        }
    }
}

impl Drop for Lock {
    fn drop(&mut self) {
        std::fs::remove_file(&self.0).ok();
    }
}

/// FNV-1a, 64 bits (stable, for file names).
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// Writes `run` to `path` through a temporary file renamed into place.
fn write_file(path: &Path, key: &str, run: &[Sample]) -> Result<(), FixtureError> {
    let io = |source| FixtureError::Io {
        path: path.to_owned(),
        source,
    };
    let tmp = path.with_extension(format!("tmp-{}", std::process::id()));
    let result = File::create(&tmp).and_then(|file| {
        let mut out = BufWriter::with_capacity(1 << 20, file);
        encode(&mut out, key, run)?;
        out.into_inner()
            .map_err(std::io::IntoInnerError::into_error)?
            .sync_all()
    });
    if let Err(e) = result.and_then(|()| std::fs::rename(&tmp, path)) {
        std::fs::remove_file(&tmp).ok();
        return Err(io(e));
    }
    Ok(())
}

/// The run stored at `path` under `key`; `None` if absent, of another key, or damaged.
fn read_file(path: &Path, key: &str) -> Option<Vec<Sample>> {
    let file = File::open(path).ok()?;
    decode(&mut BufReader::with_capacity(1 << 20, file), key).ok()
}

/// Serialises `run`: magic, key, sample and fault counts, then every field of every sample
/// (little-endian; each struct destructured in full, so a new field cannot be left out).
fn encode(out: &mut impl Write, key: &str, run: &[Sample]) -> std::io::Result<()> {
    out.write_all(MAGIC)?;
    out.write_all(&(key.len() as u64).to_le_bytes())?;
    out.write_all(key.as_bytes())?;
    out.write_all(&(run.len() as u64).to_le_bytes())?;
    let faults = run.first().map_or(0, |s| s.faults.len());
    out.write_all(&(faults as u64).to_le_bytes())?;
    let mut f = |x: f64| out.write_all(&x.to_le_bytes());
    for s in run {
        let Sample {
            index,
            time_s,
            truth,
            signals,
            measured,
            commands,
            faults: values,
        } = s;
        if values.len() != faults {
            return Err(std::io::Error::other("samples with different fault counts"));
        }
        let TruthState {
            rotor_speed_rad_s,
            generator_speed_rad_s,
            torsion_angle_rad,
            pitch_deg,
            pitch_rate_deg_s,
            generator_torque_nm,
            azimuth_rad,
        } = truth;
        let TruthSignals {
            hub_wind_m_s,
            mean_wind_m_s,
            blade_wind_m_s,
            tip_speed_ratio,
            aero_torque_nm,
            aero_power_w,
            generator_power_w,
            sensors,
        } = signals;
        let Commands {
            generator_torque_ref_nm,
            pitch_ref_deg,
            region,
            converter_input_nm,
            pitch_actuator_input_deg,
            input_generator_speed_rad_s,
            input_generator_power_w,
            generator_torque_setpoint_nm,
            pitch_setpoint_deg,
        } = commands;
        f(f64::from_bits(*index))?; // the same eight bytes as the `u64`
        f(*time_s)?;
        for x in [rotor_speed_rad_s, generator_speed_rad_s, torsion_angle_rad]
            .into_iter()
            .chain(pitch_deg)
            .chain(pitch_rate_deg_s)
            .chain([generator_torque_nm, azimuth_rad])
        {
            f(*x)?;
        }
        for x in [hub_wind_m_s, mean_wind_m_s]
            .into_iter()
            .chain(blade_wind_m_s)
            .chain([
                tip_speed_ratio,
                aero_torque_nm,
                aero_power_w,
                generator_power_w,
            ])
            .chain(sensors)
            .chain(measured)
        {
            f(*x)?;
        }
        let region = match region {
            Region::PartialLoad => 0.0,
            Region::FullLoad => 1.0,
        };
        f(region)?;
        for x in [generator_torque_ref_nm, pitch_ref_deg, converter_input_nm]
            .into_iter()
            .chain(pitch_actuator_input_deg)
            .chain([
                input_generator_speed_rad_s,
                input_generator_power_w,
                generator_torque_setpoint_nm,
            ])
            .chain(pitch_setpoint_deg)
        {
            f(*x)?;
        }
        for v in values {
            let FaultValue {
                active,
                severity,
                magnitude,
            } = v;
            f(if *active { 1.0 } else { 0.0 })?;
            f(*severity)?;
            f(*magnitude)?;
        }
    }
    Ok(())
}

/// Little-endian words read one after the other.
struct Words<'a, R>(&'a mut R);

impl<R: Read> Words<'_, R> {
    fn u64(&mut self) -> std::io::Result<u64> {
        let mut b = [0u8; 8];
        self.0.read_exact(&mut b)?;
        Ok(u64::from_le_bytes(b))
    }

    fn f64(&mut self) -> std::io::Result<f64> {
        self.u64().map(f64::from_bits)
    }

    fn array<const N: usize>(&mut self) -> std::io::Result<[f64; N]> {
        let mut v = [0.0; N];
        for x in &mut v {
            *x = self.f64()?;
        }
        Ok(v)
    }
}

/// Reads what [`encode`] wrote, checking the magic, the key and the length. Struct fields are
/// read in the order they are written in the literals (Rust evaluates them in that order).
fn decode(input: &mut impl Read, key: &str) -> std::io::Result<Vec<Sample>> {
    let bad = |what: &str| std::io::Error::new(std::io::ErrorKind::InvalidData, what.to_owned());
    let mut magic = [0u8; 8];
    input.read_exact(&mut magic)?;
    if &magic != MAGIC {
        return Err(bad("not a recording of this format"));
    }
    let mut w = Words(input);
    if w.u64()? != key.len() as u64 {
        return Err(bad("another key"));
    }
    let mut stored = vec![0u8; key.len()];
    w.0.read_exact(&mut stored)?;
    if stored != key.as_bytes() {
        return Err(bad("another key"));
    }
    let count = usize::try_from(w.u64()?).map_err(|_| bad("too many samples"))?;
    let faults = usize::try_from(w.u64()?).map_err(|_| bad("too many faults"))?;
    let mut run = Vec::with_capacity(count);
    for _ in 0..count {
        let index = w.u64()?;
        let time_s = w.f64()?;
        let truth = TruthState {
            rotor_speed_rad_s: w.f64()?,
            generator_speed_rad_s: w.f64()?,
            torsion_angle_rad: w.f64()?,
            pitch_deg: w.array()?,
            pitch_rate_deg_s: w.array()?,
            generator_torque_nm: w.f64()?,
            azimuth_rad: w.f64()?,
        };
        let signals = TruthSignals {
            hub_wind_m_s: w.f64()?,
            mean_wind_m_s: w.f64()?,
            blade_wind_m_s: w.array()?,
            tip_speed_ratio: w.f64()?,
            aero_torque_nm: w.f64()?,
            aero_power_w: w.f64()?,
            generator_power_w: w.f64()?,
            sensors: w.array::<SENSOR_COUNT>()?,
        };
        let measured = w.array::<SENSOR_COUNT>()?;
        let region = if w.f64()? == 0.0 {
            Region::PartialLoad
        } else {
            Region::FullLoad
        };
        let commands = Commands {
            generator_torque_ref_nm: w.f64()?,
            pitch_ref_deg: w.f64()?,
            region,
            converter_input_nm: w.f64()?,
            pitch_actuator_input_deg: w.array()?,
            input_generator_speed_rad_s: w.f64()?,
            input_generator_power_w: w.f64()?,
            generator_torque_setpoint_nm: w.f64()?,
            pitch_setpoint_deg: w.array()?,
        };
        let mut values = Vec::with_capacity(faults);
        for _ in 0..faults {
            values.push(FaultValue {
                active: w.f64()? != 0.0,
                severity: w.f64()?,
                magnitude: w.f64()?,
            });
        }
        run.push(Sample {
            index,
            time_s,
            truth,
            signals,
            measured,
            commands,
            faults: values,
        });
    }
    let mut rest = [0u8; 1];
    if w.0.read(&mut rest)? != 0 {
        return Err(bad("trailing bytes"));
    }
    Ok(run)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;
    use crate::scenario::builtin;

    fn short(name: &str, seconds: f64) -> Scenario {
        let mut s = builtin::resolve(name).unwrap();
        s.duration_s = seconds;
        s
    }

    #[test]
    fn a_recording_reads_back_bit_for_bit_and_only_under_its_key() {
        let scenario = short("benchmark", 3.0);
        let run = simulate(&scenario).unwrap();
        let key = key(&scenario);
        let mut bytes = Vec::new();
        encode(&mut bytes, &key, &run).unwrap();
        let back = decode(&mut bytes.as_slice(), &key).unwrap();
        assert_eq!(back, run);
        // Bit for bit, NaN and signed zeros included (`==` would not see them).
        let bits = |r: &[Sample]| {
            let mut b = Vec::new();
            encode(&mut b, "", r).unwrap();
            b
        };
        assert_eq!(bits(&back), bits(&run));
        let mut other = scenario.clone();
        other.seed += 1;
        assert!(decode(&mut bytes.as_slice(), &super::key(&other)).is_err());
        assert!(decode(&mut &bytes[..bytes.len() - 1], &key).is_err());
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(decode(&mut longer.as_slice(), &key).is_err());
    }

    #[test]
    fn a_shared_recording_equals_a_fresh_simulation_and_is_stored_once() {
        let scenario = short("thesis", 2.5);
        let shared = samples(&scenario).unwrap();
        assert_eq!(shared, simulate(&scenario).unwrap().as_slice());
        assert!(std::ptr::eq(shared, samples(&scenario).unwrap()));
        let dir = fixture_dir().expect("tests run from a cargo target folder");
        let path = dir.join(file_name(&scenario, &key(&scenario)));
        assert_eq!(read_file(&path, &key(&scenario)).unwrap(), shared);
        assert!(!path.with_extension("lock").exists());
    }

    #[test]
    fn writing_a_recording_removes_only_the_same_runs_of_other_builds() {
        let dir = fixture_dir()
            .unwrap()
            .join(format!("stale-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let names = [
            "run-seed1-10s-0000000000000001.rec",  // the fresh one
            "run-seed1-10s-0000000000000002.rec",  // same run, another build: removed
            "run-seed2-10s-0000000000000002.rec",  // another seed
            "run-seed1-100s-0000000000000002.rec", // another duration
            "run-seed1-10s-0000000000000003.lock", // not a recording
        ];
        for n in names {
            std::fs::write(dir.join(n), n).unwrap();
        }
        remove_stale(&dir, &dir.join(names[0]));
        let left: Vec<bool> = names.iter().map(|n| dir.join(n).exists()).collect();
        assert_eq!(left, [true, false, true, true, true]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_target_folder_is_found_by_either_of_cargos_marks() {
        let root = tempfile::tempdir().unwrap();
        let exe = root.path().join("target/debug/deps/integration-0123");
        std::fs::create_dir_all(exe.parent().unwrap()).unwrap();
        assert_eq!(target_folder(&exe), None, "no mark: no target folder");
        // A target folder made before cargo ran (by a script) has no CACHEDIR.TAG.
        let target = root.path().join("target");
        std::fs::write(target.join(".rustc_info.json"), "{}").unwrap();
        assert_eq!(target_folder(&exe), Some(target.as_path()));
        std::fs::remove_file(target.join(".rustc_info.json")).unwrap();
        std::fs::write(
            target.join("CACHEDIR.TAG"),
            "Signature: 8a477f597d28d172789f06886806bc55",
        )
        .unwrap();
        assert_eq!(target_folder(&exe), Some(target.as_path()));
    }

    #[test]
    fn a_lock_left_by_a_dead_process_is_taken_over() {
        let dir = fixture_dir().unwrap();
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(format!("lock-test-{}.lock", std::process::id()));
        // No process has id u32::MAX (Linux caps ids far below).
        std::fs::write(&path, u32::MAX.to_string()).unwrap();
        assert!(matches!(Lock::take(&path), LockAttempt::Held));
        let LockAttempt::Taken(lock) = Lock::take(&path) else {
            panic!("the stale lock was not removed");
        };
        assert!(
            matches!(Lock::take(&path), LockAttempt::Held),
            "ours is live"
        );
        drop(lock);
        assert!(!path.exists());
    }
}
