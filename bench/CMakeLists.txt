# Google Benchmark programs; each prints its figures (see bench/README.md for how to run them).
