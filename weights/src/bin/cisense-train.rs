//! `cisense-train`: the trainer's command line (`cisense train …` and `cisense plot-training …`
//! forward here).
use cisense_sim_host::eval::summary::{summarise, summary_md};
use cisense_weights::config::TrainConfig;
use cisense_weights::error::{Result, TrainError};
use cisense_weights::export::{compare, export_blob};
use cisense_weights::mappo::{default_dir, train, LegOptions, FIXED_ON_RESUME};
use cisense_weights::plot::plot_training;
use cisense_weights::rollout::scenarios;
use cisense_weights::{checkpoint, rollout};
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// cisense trainer: MAPPO on sim-host worlds, export to the runtime's quantised blob.
#[derive(Debug, Parser)]
#[command(name = "cisense-train", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Train (or continue) a run. Writes config.toml, log.csv, checkpoint.bin to the run folder.
    Train {
        /// Config TOML (ignored with --resume: the checkpoint carries its config).
        #[arg(long, default_value = "weights/configs/marl-n5-dagger-wsdci.toml")]
        config: PathBuf,
        /// Continue the run in this folder from its checkpoint.
        #[arg(long)]
        resume: Option<PathBuf>,
        /// Run folder (default weights/runs/<name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Stop this leg after this many updates (the run stays resumable).
        #[arg(long)]
        updates: Option<u64>,
        /// Stop this leg after this many minutes (at the next episode boundary).
        #[arg(long)]
        max_minutes: Option<f64>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Change a schedule key of the config (repeatable, TOML values), e.g.
        /// `--set bc_updates=60 --set total_steps=4000000`. Keys that shape the rollout buffers
        /// or the seeds cannot change on resume.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Workspace root (scenario paths are relative to it).
        #[arg(long, default_value = ".")]
        root: PathBuf,
    },
    /// Draw a run's learning curves (PNG).
    PlotTraining {
        /// Run folder.
        dir: PathBuf,
        /// Output picture (default DIR/curves.png).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Export a run's actor to a calibrated, quantised `.cisw` blob.
    Export {
        /// Run folder.
        #[arg(long)]
        run: PathBuf,
        /// Output blob.
        #[arg(long)]
        out: PathBuf,
        /// Calibration episodes (and as many held-out agreement episodes).
        #[arg(long, default_value_t = 6)]
        episodes: usize,
        /// Steps per calibration episode (default: the horizon).
        #[arg(long)]
        steps: Option<u32>,
        /// Workspace root.
        #[arg(long, default_value = ".")]
        root: PathBuf,
    },
    /// Average the actor and critic parameters of several checkpoints of one run (weight
    /// averaging, as SWA): a folder with the averaged `checkpoint.bin` (optimiser state,
    /// counters and config from the last input), ready for `export`.
    Average {
        /// Checkpoint files (of the same run: same shapes).
        #[arg(required = true, num_args = 2..)]
        checkpoints: Vec<PathBuf>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
    },
    /// Fold a temperature into a checkpoint's actor (both heads divided by T: same greedy
    /// actions, sampled policy = the old one at temperature T), e.g. before PPO fine-tuning of
    /// an imitation policy, and optionally a faster-speed prior into the speed head's bias and a keep-straight prior into the turn head's. Writes OUT/checkpoint.bin and OUT/config.toml (name = OUT's).
    Temper {
        /// Run folder to read.
        #[arg(long)]
        run: PathBuf,
        /// The temperature T (> 0).
        #[arg(long, default_value_t = 1.0)]
        t: f32,
        /// Then add B × k to the bias of speed logit k (a faster-speed prior; 0 = none).
        #[arg(long, default_value_t = 0.0)]
        speed_prior: f32,
        /// Then add C to the bias of the no-turn logit (a keep-straight prior; 0 = none).
        #[arg(long, default_value_t = 0.0)]
        turn_prior: f32,
        /// Output run folder.
        #[arg(long)]
        out: PathBuf,
        /// Change config keys of the new run (repeatable, TOML values; any key, it is a new
        /// run folder), e.g. `--set num_envs=16 --set ent_speed=0`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Compare the exported policy with baselines through `cisense eval`'s registry and harness
    /// (`marl`, `marl-raw`: the quantised blob behind the shield / raw; `marl-float`,
    /// `marl-float-raw`: its f32 reference; `marl-sampled`; any baseline).
    Compare {
        /// Run folder (float weights, scenario).
        #[arg(long)]
        run: PathBuf,
        /// The blob.
        #[arg(long)]
        blob: PathBuf,
        /// Methods.
        #[arg(long, default_value = "marl,marl-raw,marl-float,ws,mcpp,pm,fc,random")]
        methods: String,
        /// Team sizes.
        #[arg(long, default_value = "3,4,5")]
        robots: String,
        /// Episodes per (method, n).
        #[arg(long, default_value_t = 20)]
        episodes: usize,
        /// First seed (default: the evaluation range).
        #[arg(long, default_value_t = rollout::EVAL_SEED_MIN)]
        seed_base: u64,
        /// Per-episode CSV.
        #[arg(long)]
        csv: Option<PathBuf>,
        /// Workspace root.
        #[arg(long, default_value = ".")]
        root: PathBuf,
    },
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Cmd::Train {
            config,
            resume,
            out,
            updates,
            max_minutes,
            quiet,
            set,
            root,
        } => {
            let opts = LegOptions {
                max_updates: updates,
                max_secs: max_minutes.map(|m| m * 60.0),
                progress: !quiet,
                no_validation: false,
            };
            let (cfg, dir, resume) = match resume {
                Some(d) => {
                    let st = checkpoint::load(&d.join(checkpoint::FILE))?;
                    (st.config, d, true)
                }
                None => {
                    let cfg = TrainConfig::load(&config)?;
                    let dir = out.unwrap_or_else(|| default_dir(&root, &cfg));
                    (cfg, dir, false)
                }
            };
            let cfg = apply_set(cfg, &set, resume)?;
            let tr = train(cfg, &dir, &root, resume, &opts)?;
            println!(
                "{}: {} updates, {} env steps, {:.0} s in updates; resume with\n  cisense-train train --resume {}",
                dir.display(),
                tr.st.update,
                tr.st.env_steps,
                tr.st.wall_s,
                dir.display()
            );
            Ok(())
        }
        Cmd::PlotTraining { dir, out } => {
            let out = out.unwrap_or_else(|| dir.join("curves.png"));
            plot_training(&dir, &out)?;
            println!("wrote {}", out.display());
            Ok(())
        }
        Cmd::Average { checkpoints, out } => {
            let sts = checkpoints
                .iter()
                .map(|p| checkpoint::load(p))
                .collect::<Result<Vec<_>>>()?;
            let st = cisense_weights::checkpoint::average(&sts)?;
            std::fs::create_dir_all(&out).map_err(|e| TrainError::io(&out, e))?;
            checkpoint::save(&out.join(checkpoint::FILE), &st)?;
            let ups: Vec<String> = sts.iter().map(|s| s.update.to_string()).collect();
            println!(
                "wrote {} (mean of updates {})",
                out.join(checkpoint::FILE).display(),
                ups.join(", ")
            );
            Ok(())
        }
        Cmd::Temper {
            run,
            t,
            speed_prior,
            turn_prior,
            out,
            set,
        } => {
            let st = checkpoint::load(&run.join(checkpoint::FILE))?;
            let st = cisense_weights::checkpoint::temper(&st, t)?;
            let st = cisense_weights::checkpoint::speed_prior(&st, speed_prior)?;
            let mut st = cisense_weights::checkpoint::turn_prior(&st, turn_prior)?;
            let before = st.config.clone();
            st.config = apply_set(st.config, &set, false)?;
            let (a, b) = (&before, &st.config);
            if a.reward != b.reward || a.reward_detections != b.reward_detections {
                // The returns are a different quantity now: the running statistics of the old
                // ones would mis-scale the value targets for thousands of updates.
                st.value_norm = cisense_weights::gae::ValueNorm::default();
                println!("reward changed: value normaliser reset");
            }
            let c = &st.config;
            if c.bc_aux_coef > 0.0 && st.update < c.bc_updates + c.bc_aux_updates {
                // Inherited from the source run's config and easy to miss: the imitation term
                // acts on the heads as they are now (tempered, with priors) and pulls them back.
                println!(
                    "note: bc_aux_coef = {} still weighs an imitation term until update {} \
                     (--set bc_aux_coef=0 turns it off)",
                    c.bc_aux_coef,
                    c.bc_updates + c.bc_aux_updates
                );
            }
            if let Some(n) = out.file_name().and_then(|n| n.to_str()) {
                st.config.name = n.to_string();
            }
            std::fs::create_dir_all(&out).map_err(|e| TrainError::io(&out, e))?;
            // The curve continues: the source's log up to the checkpoint comes along.
            if let Ok(log) = std::fs::read_to_string(run.join("log.csv")) {
                let p = out.join("log.csv");
                checkpoint::write_atomic(&p, log.as_bytes()).map_err(|e| TrainError::io(&p, e))?;
            }
            checkpoint::save(&out.join(checkpoint::FILE), &st)?;
            let p = out.join("config.toml");
            checkpoint::write_atomic(&p, st.config.to_toml().as_bytes())
                .map_err(|e| TrainError::io(&p, e))?;
            println!(
                "wrote {} (update {}, heads / {t}, speed prior {speed_prior}, turn prior {turn_prior})",
                out.join(checkpoint::FILE).display(),
                st.update
            );
            Ok(())
        }
        Cmd::Export {
            run,
            out,
            episodes,
            steps,
            root,
        } => {
            let (st, val, site, fw) = load_policy(&run, &root)?;
            let ex = export_blob(&fw, &val, &site, episodes, steps)?;
            if let Some(d) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(d).map_err(|e| TrainError::io(d, e))?;
            }
            checkpoint::write_atomic(&out, &ex.blob).map_err(|e| TrainError::io(&out, e))?;
            let a = &ex.agreement;
            let report = serde_json::json!({
                "run": run.display().to_string(),
                "update": st.update,
                "env_steps": st.env_steps,
                "blob_bytes": ex.blob.len(),
                "calibration_robot_steps": ex.calibration_steps,
                "agreement_robot_steps": a.frames,
                "greedy_agreement": a.rate(),
                "max_logit_err": a.max_logit_err,
                "mean_logit_err": a.mean_logit_err,
            });
            let rp = out.with_extension("export.json");
            std::fs::write(
                &rp,
                serde_json::to_string_pretty(&report).unwrap_or_default(),
            )
            .map_err(|e| TrainError::io(&rp, e))?;
            println!(
                "wrote {} ({} bytes): greedy float≡int agreement {:.4} over {} robot-steps, max logit err {:.4}",
                out.display(),
                ex.blob.len(),
                a.rate(),
                a.frames,
                a.max_logit_err
            );
            Ok(())
        }
        Cmd::Compare {
            run,
            blob,
            methods,
            robots,
            episodes,
            seed_base,
            csv,
            root,
        } => {
            let (_, val, site, fw) = load_policy(&run, &root)?;
            let bytes = std::fs::read(&blob).map_err(|e| TrainError::io(&blob, e))?;
            let methods: Vec<String> = methods.split(',').map(|s| s.trim().to_string()).collect();
            let sizes: Vec<usize> = robots
                .split(',')
                .map(|s| {
                    s.trim()
                        .parse()
                        .map_err(|_| TrainError::Usage(format!("bad team size `{s}`")))
                })
                .collect::<Result<_>>()?;
            let t0 = std::time::Instant::now();
            let (cfg, rows) = compare(
                &val,
                &site,
                &fw,
                (&blob, bytes),
                &methods,
                &sizes,
                episodes,
                seed_base,
            )?;
            if let Some(p) = csv {
                let mut s =
                    String::from("method,robots,seed,tracking_error,occupancy_error,flow_error\n");
                for r in &rows {
                    s.push_str(&format!(
                        "{},{},{},{},{},{}\n",
                        r.method,
                        r.robots,
                        r.seed,
                        r.tracking_error,
                        r.occupancy_error,
                        r.flow_error
                    ));
                }
                std::fs::write(&p, s).map_err(|e| TrainError::io(&p, e))?;
            }
            println!("{}", summary_md(&cfg, &summarise(&cfg, &rows)));
            println!(
                "({} episodes in {:.0} s)",
                rows.len(),
                t0.elapsed().as_secs_f64()
            );
            Ok(())
        }
    }
}

/// A run's checkpoint as its float policy, with the validation scenario and its site (routes
/// computed) that export and compare evaluate it on.
fn load_policy(
    run: &Path,
    root: &Path,
) -> Result<(
    checkpoint::TrainState,
    cisense_sim_host::scenario::Scenario,
    std::sync::Arc<cisense_sim_host::world::Site>,
    cisense_runtime::policy::float::FloatWeights<Vec<f32>>,
)> {
    let st = checkpoint::load(&run.join(checkpoint::FILE))?;
    let (_, val) = scenarios(&st.config, root)?;
    let site = cisense_sim_host::world::Site::generate(&val).map_err(TrainError::sim)?;
    site.warm_routes();
    let fw = st.float_weights(rollout::norm_of(&val));
    Ok((st, val, site, fw))
}

fn apply_set(cfg: TrainConfig, set: &[String], resume: bool) -> Result<TrainConfig> {
    if set.is_empty() {
        return Ok(cfg);
    }
    let bad = |what: &str, message: String| TrainError::Config {
        what: format!("--set {what}"),
        message,
    };
    let mut table: toml::Table =
        toml::from_str(&cfg.to_toml()).map_err(|e| bad("(config)", e.to_string()))?;
    for kv in set {
        let (k, v) = kv
            .split_once('=')
            .ok_or_else(|| bad(kv, "wants KEY=VALUE".into()))?;
        let k = k.trim();
        if resume && FIXED_ON_RESUME.contains(&k) {
            return Err(TrainError::FixedOnResume(k.to_string()));
        }
        let doc: toml::Table =
            toml::from_str(&format!("x = {}", v.trim())).map_err(|e| bad(kv, e.to_string()))?;
        let val = doc
            .get("x")
            .cloned()
            .ok_or_else(|| bad(kv, "empty value".into()))?;
        table.insert(k.to_string(), val);
    }
    let text = toml::to_string(&table).map_err(|e| bad("(config)", e.to_string()))?;
    let c: TrainConfig = toml::from_str(&text).map_err(|e| bad("", e.to_string()))?;
    c.validate()?;
    Ok(c)
}

/// The update allocates and frees many short-lived tensor buffers of a few hundred KiB to a
/// few MiB. glibc's defaults hand each back to the kernel (the mmap and trim thresholds) and
/// pay page faults and zeroing on the next: ≈ 15–20 % of the update (docs/experiments.md).
/// Keep them in the heap instead. Allocation never changes a result, only its speed.
fn tune_allocator() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: `mallopt` only sets allocator parameters; called before any thread starts.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 512 << 20);
        libc::mallopt(libc::M_TOP_PAD, 64 << 20);
    }
}

fn main() -> ExitCode {
    tune_allocator();
    let _ = Path::new(".");
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
