"""The command line (``cli``: parsing; ``commands``: one function per subcommand), the main job
and the benchmarks."""
