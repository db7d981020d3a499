"""Everything a user hands in, read in one place: TOML files (scenarios, sweep specs) with
file:line:key errors, input signals by shape, CSV and .opt files, FMU archives, the limits that
bound them all, and the one error type for unusable input (exit status 2 in the CLI)."""
