"""Front ends: files in, model specs out (TOML scenario and sweep files, SSP archives), and the
SSP writer. Each front end reports what it cannot read as problems naming the file, line and key;
the checks against the FMUs are `orchestrator.validate`'s."""
