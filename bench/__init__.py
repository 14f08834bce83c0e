"""hybrid's benchmarks: thin scripts over bench.common, run as ``python -m bench.NAME``."""
