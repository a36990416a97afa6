# bench/: benchmarks that print figures. See docs/benchmarks.md for commands.
