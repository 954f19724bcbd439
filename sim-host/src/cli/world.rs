//! `cisense world`: generate, draw, describe.
use crate::map::generate;
use crate::render::{map::MapPicture, save};
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `cisense world`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Scenario file (default: the paper's setup).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Map seed (default: the scenario's `map.seed`, the canonical world).
    #[arg(long)]
    seed: Option<u64>,
    /// Picture to write (.png or .svg).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

pub fn run(a: Args) -> Result<(), String> {
    let mut scenario = super::load_scenario(a.scenario.as_deref())?;
    if let Some(s) = a.seed {
        scenario.map.seed = s;
    }
    let t = Instant::now();
    let map = generate(&scenario.map).map_err(|e| e.to_string())?;
    let ms = t.elapsed().as_secs_f64() * 1e3;
    if let Some(out) = &a.out {
        save(out, &MapPicture { map: &map })?;
    }
    let corridor_free = {
        let zm = map.zone_map();
        let g = &map.grid;
        (0..g.nx * g.ny)
            .filter(|&i| g.free_at(i))
            .filter(|&i| {
                let (x, y) = g.centre(i);
                zm.zone_of(x as f32, y as f32).is_none()
            })
            .count() as f64
            * g.cell
            * g.cell
    };
    let rooms_per_zone: Vec<usize> = (0..map.zones).map(|z| map.zone_rooms(z).count()).collect();
    let isolation = crate::map::isolation::isolation(&map);
    let isolated = crate::map::isolation::most_isolated(&map);
    if a.json {
        let v = serde_json::json!({
            "seed": scenario.map.seed,
            "width_m": map.width,
            "height_m": map.height,
            "cell_m": map.grid.cell,
            "rooms": map.rooms.len(),
            "zones": map.zones,
            "rooms_per_zone": rooms_per_zone,
            "corridors": map.corridors.len(),
            "free_area_m2": map.free_area(),
            "corridor_area_m2": corridor_free,
            "zone_isolation_m": isolation,
            "most_isolated_zone": isolated,
            "digest": map.digest(),
            "generation_ms": ms,
        });
        println!("{v}");
    } else {
        println!(
            "world seed {} — {} × {} m, {} m cells",
            scenario.map.seed, map.width, map.height, map.grid.cell
        );
        println!(
            "rooms {}  zones {}  rooms per zone {:?}",
            map.rooms.len(),
            map.zones,
            rooms_per_zone
        );
        println!(
            "free area {:.1} m² (corridors {:.1} m²)",
            map.free_area(),
            corridor_free
        );
        println!(
            "zone isolation (mean grid-path distance to the other zones, m): {}; most isolated: zone {isolated}",
            isolation
                .iter()
                .enumerate()
                .map(|(z, d)| format!("{z}: {d:.1}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
        println!("digest {}", map.digest());
        println!("generated in {ms:.1} ms");
        if let Some(out) = &a.out {
            println!("wrote {}", out.display());
        }
    }
    Ok(())
}
