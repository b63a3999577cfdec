"""Bottom layer: repository paths, atomic writes and provenance sidecars, command-line conventions, bounded caches."""
