//! `atlas-cli`: the command-line tool that packs, unpacks, inspects, validates, queries and
//! synthesises BTF material packages. A thin shell over btf-core: every command's logic lives
//! there, this crate parses arguments, reports progress and formats output.
//!
//! Exit codes: 0 success, 1 failure (including a package that does not validate), 2 bad usage.

mod args;
mod commands;
mod progress;

use clap::{Parser, Subcommand};

/// Packs, inspects, validates, queries and synthesises BTF material packages.
#[derive(Parser, Debug)]
#[command(name = "atlas-cli", version, about, long_about = None)]
struct Cli {
    /// No progress bars or informational messages (errors are still printed).
    #[arg(long, short, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Capture a synthetic material (with ground truth) into a package.
    Synth(commands::synth::Args),
    /// Pack a UTIA-style image directory (tl{θ}_pl{φ}_tv{θ}_pv{φ}.png|.exr), a Bonn UBO2003 /
    /// ATRIUM `.zip` archive, or a Bonn DFMF `.btf` file (UBO2014), into a package.
    Pack(commands::pack::Args),
    /// Write a package back out as one UTIA-style image per (light, view).
    Unpack(commands::unpack::Args),
    /// Describe a package: layouts, counts, sizes, encoding, bytes, value range.
    Inspect(commands::inspect::InspectArgs),
    /// Read every slice of a package and report every problem (exit code 1 if any).
    Validate(commands::inspect::ValidateArgs),
    /// List a layout's directions in storage order with their atlas cells.
    Layout(commands::layout::LayoutArgs),
    /// The indices and weights btf-core uses for one direction.
    Weights(commands::layout::WeightsArgs),
    /// The reference sampler's linear RGB for one point, light and view.
    Sample(commands::query::SampleArgs),
    /// The generator's exact value for one point, light and view (ground truth).
    Truth(commands::query::TruthArgs),
    /// Factorise a package to a rank (every light resident in bounded memory), or to a Bonn
    /// DFMF `.btf` file.
    Compress(commands::compress::Args),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let ctx = progress::Context { quiet: cli.quiet };
    let result = match cli.command {
        Command::Synth(a) => commands::synth::run(a, &ctx),
        Command::Pack(a) => commands::pack::run(a, &ctx),
        Command::Unpack(a) => commands::unpack::run(a, &ctx),
        Command::Inspect(a) => commands::inspect::inspect(a),
        Command::Validate(a) => commands::inspect::validate(a, &ctx),
        Command::Layout(a) => commands::layout::layout(a),
        Command::Weights(a) => commands::layout::weights(a),
        Command::Sample(a) => commands::query::sample(a),
        Command::Truth(a) => commands::query::truth(a),
        Command::Compress(a) => commands::compress::run(a, &ctx),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            // One line: the context chain joined, most general first, skipping causes that the
            // message before them already quotes.
            let mut line = String::new();
            for cause in e.chain().map(ToString::to_string) {
                if !line.contains(&cause) {
                    if !line.is_empty() {
                        line.push_str(": ");
                    }
                    line.push_str(&cause);
                }
            }
            if refuses_to_replace(&e) {
                line.push_str(" (pass --force to replace it)");
            }
            eprintln!("error: {line}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// Whether `e` is btf-core refusing to overwrite an output (which `--force` allows).
fn refuses_to_replace(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<btf_core::BtfError>()
            .is_some_and(btf_core::BtfError::refuses_to_replace)
    })
}
