//! `cisense run`: one episode, its three errors, optionally a picture and a JSON-lines trace.
use crate::episode::{
    record::Recorder, run_episode_with, trace::TraceWriter, Env, EpisodeOptions, Sensing,
};
use crate::eval::methods::{Baselines, Method};
use crate::planners::marl::MarlModel;
use crate::render::{episode::EpisodePicture, save};
use crate::world::Site;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::BufWriter;
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `cisense run`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Planner: any method of `cisense eval` (random, still, fc, ws, mcpp, pm, sf, marl, marl-raw,
    /// marl-paper, …; FC: `--robots` fixed cameras, no robots).
    #[arg(long, default_value = "random")]
    planner: String,
    /// Policy blob of the `marl` methods.
    #[arg(long, default_value = super::eval::DEFAULT_POLICY)]
    policy: PathBuf,
    /// Paper-observation blob of the `marl-paper` ablation.
    #[arg(long, default_value = super::eval::DEFAULT_PAPER_POLICY)]
    paper_policy: PathBuf,
    /// Team size N (default: the scenario's `robots.count`).
    #[arg(long)]
    robots: Option<usize>,
    /// Episode seed (humans, robot starts, noise; the building is `map.seed`'s).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Scenario file (default: the paper's setup).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Steps (default: the scenario's `episode.horizon`).
    #[arg(long)]
    steps: Option<u32>,
    /// Episode picture to write: .png or .svg (the whole episode's trajectories), or .gif (an
    /// animation: humans seen / unseen, the belief's estimates as ghosts, robots and fixed
    /// cameras with their fields of view, the three errors over time).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Animation: one frame every K steps (.gif only).
    #[arg(long, default_value_t = 2)]
    frame_every: usize,
    /// JSON-lines trace to write (schema: docs/trace.md).
    #[arg(long)]
    trace: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

pub fn run(a: Args) -> Result<(), String> {
    let mut scenario = super::load_scenario(a.scenario.as_deref())?;
    if let Some(n) = a.robots {
        scenario.robots.count = n;
    }
    scenario.validate().map_err(|e| e.to_string())?;
    super::check_steps(a.steps)?;
    let t = Instant::now();
    let site = Site::generate(&scenario).map_err(|e| e.to_string())?;
    let site_ms = t.elapsed().as_secs_f64() * 1e3;
    // Every planner comes from the evaluation's method registry, which precomputes the
    // baselines' routes; FC is "no robots, --robots fixed cameras".
    let m = Method::parse(&a.planner).map_err(|e| e.to_string())?;
    let n = scenario.robots.count;
    let mut base = Baselines::prepare(site.clone(), &[m], &[n]).map_err(|e| e.to_string())?;
    if m.needs_policy() {
        let model = MarlModel::load(&a.policy).map_err(|e| e.to_string())?;
        base.set_marl(model).map_err(|e| e.to_string())?;
    }
    if m.needs_paper_policy() {
        let model = MarlModel::load(&a.paper_policy).map_err(|e| e.to_string())?;
        base.set_marl_paper(model).map_err(|e| e.to_string())?;
    }
    let team = base.team(m, n);
    scenario.robots.count = team.robots;
    let fixed = team.fixed_cameras;
    let mut planner = base.make_planner(m, n).map_err(|e| e.to_string())?;
    let mut env = Env::new(
        &scenario,
        site.clone(),
        a.seed,
        fixed.clone(),
        Sensing::Team,
    )
    .map_err(|e| e.to_string())?;
    let steps = a.steps.unwrap_or(scenario.episode.horizon);
    let mut trace = match &a.trace {
        Some(p) => {
            if let Some(d) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(d)
                    .map_err(|e| format!("cannot create {}: {e}", d.display()))?;
            }
            let f = std::fs::File::create(p)
                .map_err(|e| format!("cannot write {}: {e}", p.display()))?;
            Some(TraceWriter::new(BufWriter::new(f), planner.name()))
        }
        None => None,
    };
    let gif = a
        .out
        .as_ref()
        .is_some_and(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("gif")));
    if a.frame_every == 0 {
        return Err("--frame-every must be at least 1".into());
    }
    let mut record = if gif {
        Recorder::animated()
    } else {
        Recorder::default()
    };
    let bar = ProgressBar::new(u64::from(steps) + 1);
    bar.set_style(
        ProgressStyle::with_template("episode {bar:30} {pos}/{len} steps {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let t = Instant::now();
    let result = run_episode_with(
        &mut env,
        planner.as_mut(),
        &EpisodeOptions {
            steps: Some(steps),
            ..EpisodeOptions::default()
        },
        &mut |w, v| {
            if a.out.is_some() {
                record.observe(w, v);
            }
            if let Some(tr) = trace.as_mut() {
                tr.observe(w, v);
            }
            if v.output.step % 64 == 0 {
                bar.set_position(u64::from(v.output.step) + 1);
            }
        },
    )
    .map_err(|e| e.to_string())?;
    bar.finish_and_clear();
    let episode_ms = t.elapsed().as_secs_f64() * 1e3;
    if let Some(tr) = trace {
        tr.finish().map_err(|e| format!("trace: {e}"))?;
    }
    if let (Some(out), true) = (&a.out, gif) {
        crate::render::animation::Animation {
            map: &site.map,
            camera: *env.world().camera(),
            record: &record,
            fixed_cameras: &fixed,
            title: format!(
                "{} · {} robots · seed {}",
                result.planner, scenario.robots.count, a.seed
            ),
            every: a.frame_every,
            delay_cs: 8,
        }
        .save(out)?;
    } else if let Some(out) = &a.out {
        let pic = EpisodePicture {
            map: &site.map,
            camera: *env.world().camera(),
            record: &record,
            fixed_cameras: &fixed,
            extra_paths: planner.planned_paths(),
            extra_fovs: vec![],
            title: format!(
                "{} · {} robots · seed {} · t = {}",
                result.planner, scenario.robots.count, a.seed, result.steps
            ),
        };
        save(out, &pic)?;
    }
    if a.json {
        println!(
            "{}",
            serde_json::to_string(&result).map_err(|e| e.to_string())?
        );
    } else {
        println!(
            "{} · {} robots · {} humans · seed {} · {} steps",
            result.planner, scenario.robots.count, scenario.humans.count, a.seed, result.steps
        );
        println!("tracking error   {:.3} m", result.tracking_error);
        println!("occupancy error  {:.3}", result.occupancy_error);
        println!("flow error       {:.3}", result.flow_error);
        println!(
            "rewards (sum)    tracking {:.1}  occupancy {:.1}  flow {:.1}",
            result.rewards.tracking, result.rewards.occupancy, result.rewards.flow
        );
        println!("digest {}", result.digest);
        println!("site {site_ms:.0} ms, episode {episode_ms:.0} ms");
        for p in [&a.out, &a.trace].into_iter().flatten() {
            println!("wrote {}", p.display());
        }
    }
    Ok(())
}
