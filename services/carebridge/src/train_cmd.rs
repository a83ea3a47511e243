pub fn run(_a: &crate::cli::TrainArgs) -> anyhow::Result<()> { anyhow::bail!("todo") }
