//! The method registry: a method name → its team (robots, fixed cameras) and its planner.
//!
//! Adding a method is one variant of [`Method`] with its name in [`Method::ALL`], one arm in
//! [`Baselines::team`] (if its team differs from "n robots") and one arm in
//! [`Baselines::make_planner`].
//!
//! Everything a baseline computes from the map alone is computed once per map and team size and
//! shared across episodes and threads ([`Baselines::prepare`]): FC's greedy placement (one
//! placement serves every size, greedy being prefix-consistent), WS's goal fields, MCPP's
//! routes and PM's speed profiles per team size.
use super::EvalError;
use crate::planners::fc::{self, FcPlanner, Placement};
use crate::planners::marl::{Acting, MarlModel, MarlPlanner, PolicyWeights};
use crate::planners::mcpp::{self, McppPlan, McppPlanner};
use crate::planners::nav::DriveLimits;
use crate::planners::pm::{self, PmPlan, PmPlanner};
use crate::planners::sf::{SfPlanner, SfSite};
use crate::planners::shield;
use crate::planners::ws::{WsPlanner, WsSite};
use crate::planners::wsd::WsdPlanner;
use crate::planners::{Planner, RandomPlanner, StillPlanner};
use crate::sensors::camera::{Camera, Pose};
use crate::world::Site;
use cisense_runtime::policy::arch::Obs;
use cisense_runtime::policy::float::packed::HostF32;
use cisense_runtime::policy::float::FloatWeights;
use cisense_runtime::shield::Shield;
use std::collections::BTreeMap;
use std::fmt;
use std::sync::Arc;

/// An evaluated method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Method {
    /// Fixed cameras: no robots, `n` greedily placed cameras.
    Fc,
    /// Waypoint sampling.
    Ws,
    /// Waypoint sampling restricted to the policy's 3 × 3 discrete actions (reference row:
    /// what the discrete action set costs WS).
    Wsd,
    /// Coordinated waypoint sampling: rooms split among robots, the stalest likely room first
    /// (reference row, our addition; continuous commands like WS).
    Wsc,
    /// Coordinated waypoint sampling with the discrete actions (the trainer's teacher).
    Wsdc,
    /// Multi-robot spanning-tree coverage loops.
    Mcpp,
    /// Persistent monitoring: MCPP loops at LP speed profiles.
    Pm,
    /// Stalest first: robots assigned to the team belief's stalest estimates by age and path
    /// distance (the heuristic that reads the learned policy's input, issue 19).
    Sf,
    /// Uniformly random discrete actions (sanity row).
    Random,
    /// Robots stand still (sanity row).
    Still,
    /// The learned policy through the runtime's quantised path, behind the wall shield
    /// ([`crate::planners::shield`]): the product's MARL (needs a policy blob).
    Marl,
    /// The same policy without the shield: its greedy action executed as is (ablation row).
    MarlRaw,
    /// The paper-observation ablation (issue 19): a policy trained by the same from-scratch
    /// recipe and budget on the paper's observation (this frame's detections only, no belief
    /// tokens), quantised, behind the shield — what the belief input adds is `marl` − this
    /// row (needs a paper-mode blob, `--paper-policy`).
    MarlPaper,
    /// The same quantised policy, actions sampled from its distribution (the reward analysis's
    /// varied behaviour).
    MarlSampled,
    /// The runtime's f32 reference of the policy behind the shield (needs float weights: the
    /// trainer's `compare` supplies them).
    MarlFloat,
    /// The f32 reference without the shield.
    MarlFloatRaw,
}

impl Method {
    /// Every method, in report order.
    pub const ALL: &'static [Method] = &[
        Method::Fc,
        Method::Ws,
        Method::Mcpp,
        Method::Pm,
        Method::Sf,
        Method::Wsc,
        Method::Wsd,
        Method::Wsdc,
        Method::Random,
        Method::Still,
        Method::Marl,
        Method::MarlRaw,
        Method::MarlPaper,
        Method::MarlSampled,
        Method::MarlFloat,
        Method::MarlFloatRaw,
    ];
    /// The main suite's default methods.
    pub const MAIN: &'static [Method] =
        &[Method::Fc, Method::Ws, Method::Mcpp, Method::Pm, Method::Sf];

    /// Short name (CSV, CLI).
    pub fn name(self) -> &'static str {
        match self {
            Method::Fc => "fc",
            Method::Ws => "ws",
            Method::Wsd => "wsd",
            Method::Wsc => "wsc",
            Method::Wsdc => "wsdc",
            Method::Mcpp => "mcpp",
            Method::Pm => "pm",
            Method::Sf => "sf",
            Method::Random => "random",
            Method::Still => "still",
            Method::Marl => "marl",
            Method::MarlRaw => "marl-raw",
            Method::MarlPaper => "marl-paper",
            Method::MarlSampled => "marl-sampled",
            Method::MarlFloat => "marl-float",
            Method::MarlFloatRaw => "marl-float-raw",
        }
    }

    /// Display label (tables, plots).
    pub fn label(self) -> &'static str {
        match self {
            Method::Fc => "FC",
            Method::Ws => "WS",
            Method::Wsd => "WS-D",
            Method::Wsc => "WS-C",
            Method::Wsdc => "WS-DC",
            Method::Mcpp => "MCPP",
            Method::Pm => "PM",
            Method::Sf => "SF",
            Method::Random => "Random",
            Method::Still => "Still",
            Method::Marl => "MARL",
            Method::MarlRaw => "MARL-raw",
            Method::MarlPaper => "MARL-paper",
            Method::MarlSampled => "MARL-sampled",
            Method::MarlFloat => "MARL-float",
            Method::MarlFloatRaw => "MARL-float-raw",
        }
    }

    /// Whether the method runs the quantised policy (and so needs a policy blob).
    pub fn needs_policy(self) -> bool {
        matches!(self, Method::Marl | Method::MarlRaw | Method::MarlSampled)
    }

    /// Whether the method runs the paper-observation blob (the `marl-paper` ablation).
    pub fn needs_paper_policy(self) -> bool {
        self == Method::MarlPaper
    }

    /// Whether the method runs the f32 reference (and so needs float weights).
    pub fn needs_float(self) -> bool {
        matches!(self, Method::MarlFloat | Method::MarlFloatRaw)
    }

    /// Parses a name.
    pub fn parse(s: &str) -> Result<Method, EvalError> {
        Method::ALL
            .iter()
            .copied()
            .find(|m| m.name() == s.trim().to_ascii_lowercase())
            .ok_or_else(|| EvalError::UnknownMethod {
                name: s.to_string(),
                known: Method::ALL.iter().map(|m| m.name()).collect(),
            })
    }

    /// Parses a comma-separated list (duplicates removed, order kept).
    pub fn parse_list(s: &str) -> Result<Vec<Method>, EvalError> {
        let mut out = Vec::new();
        for part in s.split(',').filter(|p| !p.trim().is_empty()) {
            let m = Method::parse(part)?;
            if !out.contains(&m) {
                out.push(m);
            }
        }
        if out.is_empty() {
            return Err(EvalError::Usage("--methods is empty".into()));
        }
        Ok(out)
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A team for one episode.
#[derive(Clone, Debug, PartialEq)]
pub struct Team {
    /// Mobile robots.
    pub robots: usize,
    /// Fixed cameras.
    pub fixed_cameras: Vec<Pose>,
}

/// Precomputed baselines for one site.
pub struct Baselines {
    site: Arc<Site>,
    scenario_cameras: Vec<Pose>,
    fc: Option<Placement>,
    ws: Option<Arc<WsSite>>,
    sf: Option<Arc<SfSite>>,
    mcpp: BTreeMap<usize, Arc<McppPlan>>,
    pm: BTreeMap<usize, Arc<PmPlan>>,
    /// (method, team size) whose precomputation failed, with the reason: their planners are
    /// refused ([`Baselines::make_planner`]), every other method still runs.
    failed: BTreeMap<(Method, usize), String>,
    marl: Option<MarlModel>,
    paper: Option<MarlModel>,
    float: Option<FloatWeights<HostF32>>,
    shield: Option<Arc<Shield>>,
}

impl Baselines {
    /// Precomputes what `methods` need for `sizes` on `site`.
    pub fn prepare(
        site: Arc<Site>,
        methods: &[Method],
        sizes: &[usize],
    ) -> Result<Baselines, EvalError> {
        let s = &site.scenario;
        let map = &site.map;
        let max = sizes.iter().copied().max().unwrap_or(0);
        let scenario_cameras = fc::scenario_cameras(s, map);
        let mut b = Baselines {
            scenario_cameras,
            fc: None,
            ws: None,
            sf: None,
            mcpp: BTreeMap::new(),
            pm: BTreeMap::new(),
            failed: BTreeMap::new(),
            marl: None,
            paper: None,
            float: None,
            shield: None,
            site: site.clone(),
        };
        if methods.contains(&Method::Fc) {
            let f = &s.fixed_cameras;
            b.fc = Some(fc::greedy(
                map,
                &Camera::new(&s.camera),
                max,
                f.headings,
                f.stride,
            ));
        }
        let ws_family = [Method::Ws, Method::Wsd, Method::Wsc, Method::Wsdc];
        if ws_family.iter().any(|m| methods.contains(m)) {
            b.ws = Some(Arc::new(WsSite::new(&site)));
        }
        if methods.contains(&Method::Sf) {
            let limits = DriveLimits::from_scenario(s);
            b.sf = Some(Arc::new(SfSite::new(map.clone(), limits)));
        }
        if methods.contains(&Method::Mcpp) || methods.contains(&Method::Pm) {
            for &n in sizes.iter().filter(|&&n| n > 0) {
                match mcpp::plan(map, s, n) {
                    Ok(p) => {
                        b.mcpp.insert(n, Arc::new(p));
                    }
                    Err(e) => {
                        for m in [Method::Mcpp, Method::Pm] {
                            b.failed.insert((m, n), e.clone());
                        }
                    }
                }
            }
        }
        if methods.contains(&Method::Pm) {
            for (&n, m) in &b.mcpp {
                match pm::plan(map, s, m.clone()) {
                    Ok(p) => {
                        b.pm.insert(n, Arc::new(p));
                    }
                    Err(e) => {
                        b.failed.insert((Method::Pm, n), e);
                    }
                }
            }
        }
        Ok(b)
    }

    /// Sets the blob the quantised `marl` methods run (checked against the site's scenario).
    pub fn set_marl(&mut self, model: MarlModel) -> Result<(), EvalError> {
        model
            .check(&self.site.scenario)
            .map_err(|e| EvalError::Plan(e.to_string()))?;
        self.marl = Some(model);
        self.build_shield()
    }

    /// Sets the paper-observation blob the `marl-paper` ablation runs (checked against the
    /// site's scenario; a blob that reads the belief is refused, or the row would not be the
    /// ablation its name says).
    pub fn set_marl_paper(&mut self, model: MarlModel) -> Result<(), EvalError> {
        if model.weights.obs != Obs::Paper {
            return Err(EvalError::Plan(format!(
                "marl-paper needs a paper-observation blob; this one reads the `{}` tokens",
                model.weights.obs.name()
            )));
        }
        model
            .check(&self.site.scenario)
            .map_err(|e| EvalError::Plan(e.to_string()))?;
        self.paper = Some(model);
        self.build_shield()
    }

    /// Sets the f32 weights the `marl-float` methods run.
    pub fn set_float(&mut self, weights: FloatWeights<Vec<f32>>) -> Result<(), EvalError> {
        weights
            .check()
            .map_err(|e| EvalError::Plan(format!("float weights: {e:?}")))?;
        self.float = Some(weights.host_packed());
        self.build_shield()
    }

    /// The site's wall shield (built once, for the `marl` methods).
    fn build_shield(&mut self) -> Result<(), EvalError> {
        if self.shield.is_none() {
            let shield = shield::for_site(&self.site.map.grid, &self.site.scenario)
                .map_err(|e| EvalError::Plan(format!("wall shield: {e}")))?;
            self.shield = Some(Arc::new(shield));
        }
        Ok(())
    }

    /// The site.
    pub fn site(&self) -> &Arc<Site> {
        &self.site
    }

    /// The team of `method` at team size `n`.
    pub fn team(&self, method: Method, n: usize) -> Team {
        match method {
            Method::Fc => Team {
                robots: 0,
                fixed_cameras: self
                    .fc
                    .as_ref()
                    .map(|p| p.poses.iter().take(n).copied().collect())
                    .unwrap_or_default(),
            },
            _ => Team {
                robots: n,
                fixed_cameras: self.scenario_cameras.clone(),
            },
        }
    }

    /// A fresh planner of `method` for team size `n` (borrowing what was prepared).
    pub fn make_planner(
        &self,
        method: Method,
        n: usize,
    ) -> Result<Box<dyn Planner + '_>, EvalError> {
        if let Some(e) = self.failed.get(&(method, n)) {
            return Err(EvalError::Plan(format!("{method} n={n}: {e}")));
        }
        let missing = || EvalError::Plan(format!("{method} was not prepared for {n} robots"));
        let map = self.site.map.clone();
        let blob = || {
            self.marl
                .map(|m| PolicyWeights::Quantised(m.weights))
                .ok_or_else(|| EvalError::Plan(format!("{method} needs a policy blob (--policy)")))
        };
        let paper = || {
            self.paper
                .map(|m| PolicyWeights::Quantised(m.weights))
                .ok_or_else(|| {
                    EvalError::Plan(format!("{method} needs a paper-mode blob (--paper-policy)"))
                })
        };
        let float = || {
            self.float
                .as_ref()
                .map(PolicyWeights::Float)
                .ok_or_else(|| {
                    EvalError::Plan(format!(
                        "{method} needs the policy's float weights (cisense-train compare)"
                    ))
                })
        };
        let marl = |w, acting| Box::new(MarlPlanner::new(w, acting, self.shield.clone()));
        Ok(match method {
            Method::Fc => Box::new(FcPlanner::default()),
            Method::Ws => Box::new(WsPlanner::new(self.ws.clone().ok_or_else(missing)?)),
            Method::Wsd => Box::new(WsdPlanner::new(self.ws.clone().ok_or_else(missing)?)),
            Method::Wsc => {
                Box::new(WsPlanner::new(self.ws.clone().ok_or_else(missing)?).coordinated())
            }
            Method::Wsdc => Box::new(WsdPlanner::coordinated(
                self.ws.clone().ok_or_else(missing)?,
            )),
            Method::Mcpp => Box::new(McppPlanner::new(
                self.mcpp.get(&n).cloned().ok_or_else(missing)?,
                map,
            )),
            Method::Pm => Box::new(PmPlanner::new(
                self.pm.get(&n).cloned().ok_or_else(missing)?,
                map,
            )),
            Method::Sf => Box::new(SfPlanner::new(self.sf.clone().ok_or_else(missing)?)),
            Method::Random => Box::new(RandomPlanner::default()),
            Method::Still => Box::new(StillPlanner),
            Method::Marl => marl(blob()?, Acting::Shielded),
            Method::MarlRaw => marl(blob()?, Acting::Greedy),
            Method::MarlPaper => marl(paper()?, Acting::Shielded),
            Method::MarlSampled => marl(blob()?, Acting::Sampled),
            Method::MarlFloat => marl(float()?, Acting::Shielded),
            Method::MarlFloatRaw => marl(float()?, Acting::Greedy),
        })
    }

    /// Records that `method` cannot run at team size `n` (its planner is then refused).
    pub fn mark_failed(&mut self, method: Method, n: usize, reason: String) {
        self.failed.insert((method, n), reason);
    }

    /// The (method, team size) cells whose precomputation failed, with the reason.
    pub fn failed(&self) -> &BTreeMap<(Method, usize), String> {
        &self.failed
    }

    /// FC's placement, if prepared.
    pub fn fc_placement(&self) -> Option<&Placement> {
        self.fc.as_ref()
    }

    /// The MCPP plan for `n` robots, if prepared.
    pub fn mcpp_plan(&self, n: usize) -> Option<&Arc<McppPlan>> {
        self.mcpp.get(&n)
    }

    /// The PM plan for `n` robots, if prepared.
    pub fn pm_plan(&self, n: usize) -> Option<&Arc<PmPlan>> {
        self.pm.get(&n)
    }
}
