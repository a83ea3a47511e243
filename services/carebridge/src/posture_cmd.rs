pub fn eval(_a: &crate::cli::EvalArgs) -> anyhow::Result<()> { anyhow::bail!("todo") }
