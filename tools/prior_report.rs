//! Merges prior-suite results (`prior.json` of `rearrange eval --suite prior`, e.g. the DDPM and
//! the flow rows of two `--prior-rows` runs on the same scenes) into one table and one pair of
//! plots, so models run apart can be read side by side. The random-placement baseline is kept
//! once (from the first file that has it); any other repeated setting name is an error.
//!
//! `cargo run --release --example prior_report -- OUT_DIR A/prior.json B/prior.json ...`
//! writes `OUT_DIR/prior.md`, `OUT_DIR/prior.json` and the plots.
use rearrange::eval::prior::{PriorSummary, BASELINE_GROUP};
use rearrange::eval::report::{prior_markdown, prior_plots, push_plot_links, write_json, write_text};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some((out, inputs)) = args.split_first().filter(|(_, inputs)| !inputs.is_empty()) else {
        return Err("usage: prior_report OUT_DIR PRIOR_JSON...".into());
    };
    let out = std::path::Path::new(out);
    std::fs::create_dir_all(out)?;
    let mut rows: Vec<PriorSummary> = Vec::new();
    for input in inputs {
        let text = std::fs::read_to_string(input).map_err(|e| format!("{input}: {e}"))?;
        let file_rows: Vec<PriorSummary> = serde_json::from_str(&text).map_err(|e| format!("{input}: {e}"))?;
        for row in file_rows {
            if rows.iter().any(|r| r.name == row.name) {
                if row.group == BASELINE_GROUP {
                    continue;
                }
                return Err(format!("{input}: setting {} is in an earlier file too", row.name).into());
            }
            rows.push(row);
        }
    }
    write_json(&out.join("prior.json"), &rows)?;
    let mut md = prior_markdown(&rows);
    push_plot_links(&mut md, &prior_plots(out, &rows)?);
    write_text(&out.join("prior.md"), &md)?;
    print!("{md}");
    Ok(())
}
