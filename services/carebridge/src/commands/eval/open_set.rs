//! `carebridge eval --task open-set`: activities that can say "I don't know". The ordinary
//! protocol with the open set off and on (what it costs the known classes), then every class
//! left out of training in turn (`carebridge_datasets::open_set`), written as a report folder.

use super::activity::group_column;
use super::EvalArgs;
use crate::progress::{command_line, spinner};
use anyhow::{bail, Context, Result};
use carebridge_datasets::evaluate::{self, Method, Selection};
use carebridge_datasets::metrics::Summary;
use carebridge_datasets::open_set;
use carebridge_datasets::protocol::Protocol;
use carebridge_datasets::DatasetSpec;
use carebridge_har::activity::{ActivityParams, OpenSetChoice};
use carebridge_har::cluster::KeyPoseMemo;

/// The recognizer's default activity window, in seconds (`recognizer.window_s`): the open set
/// is fitted on segments this long unless `--open-set` says otherwise.
const LIVE_WINDOW_S: f64 = 4.0;

pub fn eval(args: &EvalArgs) -> Result<()> {
    let spec = DatasetSpec::parse(&args.data.dataset, &args.data.data)?;
    let bar = spinner(&format!("reading {}", spec.path().display()));
    let dataset = args.data.read_at_model_rate(&spec)?;
    bar.finish_with_message(format!(
        "{}: {} recordings",
        dataset.name,
        dataset.recordings.len()
    ));
    if dataset.bodies != 1 {
        bail!("the open-set measurement is for one-body activity datasets");
    }
    let mut params = args.method.params(1)?;
    if params.open_set == OpenSetChoice::Off {
        // fitted as the service uses it: on segments as long as a live window (4 s)
        params.open_set = OpenSetChoice::Segments {
            frames: (LIVE_WINDOW_S * dataset.fps).ceil().max(1.0) as usize,
        };
    }
    let group = group_column(args, &spec);
    let selection = if args.no_select {
        Selection::Fixed
    } else {
        Selection::Inner
    };
    let protocol = Protocol::Loso;
    let recordings = &dataset.recordings;
    let run = |open_set: OpenSetChoice, what: &str| -> Result<Summary> {
        let bar = spinner(what);
        let method = Method::Activity {
            params: ActivityParams { open_set, ..params },
        };
        let r = evaluate::run(
            recordings,
            &protocol,
            &method,
            selection,
            group.as_deref(),
            args.method.seed,
            &|m: &str| bar.set_message(format!("{what}: {m}")),
        )?;
        bar.finish_with_message(format!(
            "{what}: macro precision {:.1} %, recall {:.1} %",
            100.0 * r.summary.macro_precision,
            100.0 * r.summary.macro_recall
        ));
        Ok(r.summary)
    };
    // one key-pose memo for the three runs: they cluster the same recordings the same way
    let memo = KeyPoseMemo::new();
    let closed = memo.scope(|| run(OpenSetChoice::Off, "every class, open set off"))?;
    let open = memo.scope(|| run(params.open_set, "every class, open set on"))?;
    let bar = spinner("leaving each class out");
    let report = memo.scope(|| {
        open_set::evaluate(
            recordings,
            &Method::Activity { params },
            group.as_deref(),
            &|m: &str| bar.set_message(format!("leaving each class out: {m}")),
        )
    })?;
    bar.finish_with_message("leaving each class out: done");
    let dir = &args.report;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let json = serde_json::json!({
        "command": command_line(),
        "dataset": dataset.name,
        "protocol": protocol.name(),
        "selection": format!("{selection:?}"),
        "params": params,
        "closed": closed,
        "open": open,
        "left_out": report,
    });
    std::fs::write(
        dir.join("report.json"),
        serde_json::to_string_pretty(&json)?,
    )?;
    let pr = |s: &Summary| {
        format!(
            "{:.1} / {:.1}",
            100.0 * s.macro_precision,
            100.0 * s.macro_recall
        )
    };
    let md = format!(
        "# Open set: {} ({}, settings {})\n\n`{}`\n\n| every class trained | macro precision / recall |\n|---|---|\n| open set off | {} |\n| open set on | {} |\n\nEach class left out of training in turn ({}, settings fixed as given):\n\n{}",
        dataset.name,
        protocol.name(),
        if selection == Selection::Inner { "chosen inside the training folds" } else { "fixed" },
        command_line(),
        pr(&closed),
        pr(&open),
        group.as_deref().map_or("all recordings".to_string(), |g| format!("within each {g}")),
        open_set::markdown(&report)
    );
    std::fs::write(dir.join("report.md"), &md)?;
    std::fs::write(dir.join("left_out.svg"), open_set::chart(&report))?;
    println!(
        "open set off {}, on {} (macro P / R); left-out classes answered unknown {}/{}, mean AUROC {:.2}; known withheld {}/{}",
        pr(&closed),
        pr(&open),
        report.unknown,
        report.tested,
        report.mean_auroc,
        report.known_unknown,
        report.known_tested
    );
    println!("report written to {}", dir.display());
    Ok(())
}
