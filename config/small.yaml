# A small, fast synthetic session (612x512) for tests and quick looks:
#   snakemake --configfile config/small.yaml
# Merged over config/config.yaml (nested keys not given here keep their defaults).
synthetic:
  size: small
