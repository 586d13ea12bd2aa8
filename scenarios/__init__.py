"""Scenario files shipped with pymunkbed (SI units); paper.toml is the embedded default."""
