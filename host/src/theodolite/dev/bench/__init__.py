"""The benchmarks behind `theodolite bench ...`: each prints a table and a machine-readable
last line for benchreport."""
