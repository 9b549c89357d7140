//! `gestus schedule`: the resolved sync times of every behaviour.

use anyhow::Result;

use gestus::realize::Planner;

use super::assets::AssetArgs;

/// Schedules with the assets `realize` would play with, so the times and warnings are
/// those it reports.
pub fn run(input: &str, json: bool, assets: &AssetArgs) -> Result<()> {
    let (_, doc) = super::read_bml(input)?;
    let assets = assets.load()?;
    let schedule = Planner::new(&assets)?.schedule_checked(&doc, &assets);
    if json {
        println!("{}", serde_json::to_string(&schedule)?);
        return Ok(());
    }
    for block in &schedule.blocks {
        println!(
            "block {} {:.3}..{:.3} s {:?}",
            block.id, block.start, block.end, block.status
        );
    }
    for b in &schedule.behaviours {
        let syncs: Vec<String> = b.syncs().map(|(n, t)| format!("{n}={t:.3}")).collect();
        println!(
            "  {}:{} {} {}",
            b.block,
            b.id,
            b.kind.element_name(),
            syncs.join(" ")
        );
    }
    for fb in &schedule.feedback {
        eprintln!("{}", serde_json::to_string(fb)?);
    }
    Ok(())
}
