//! `ballbot campaign`: the paper's pipeline on many plants (the flags are the library's
//! `CampaignArgs`).

use std::process::ExitCode;

use anyhow::Result;
use autopilot::campaign::cli::CampaignArgs;

/// Runs the campaign, prints the table, writes the report; fails if a plant did.
pub fn campaign(args: &CampaignArgs) -> Result<ExitCode> {
    let options = args.options();
    let report = autopilot::campaign::run_campaign(&options, |line| eprintln!("{line}"))?;
    print!("{}", report.table());
    for path in autopilot::campaign::write_report(&report, &options.out)? {
        println!("  written: {}", path.display());
    }
    if report.summary.failed > 0 {
        anyhow::bail!(
            "{} of {} plants failed (the verdict column says why)",
            report.summary.failed,
            report.summary.plants
        );
    }
    Ok(ExitCode::SUCCESS)
}
