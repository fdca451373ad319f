"""The harness: configs, the run grid, caching, the results store, and the `bench` CLI."""
